"""The ComfyUI nodes called as ComfyUI calls them (ComfyUI itself is not installable from
PyPI): the package imported as a custom-node folder is, every node's INPUT_TYPES checked
against its FUNCTION's parameters and RETURN_TYPES, then a graph run by hand with the bundled
model: load model -> point cloud from the nut -> generate (best of 2, 40 faces) -> save."""
import importlib.util
import inspect
import json
import os
import sys

import numpy as np
import pytest

import treemesh

HERE = os.path.dirname(os.path.abspath(__file__))
SRC = os.environ.get("TREEMESH_SOURCE_DIR", os.path.join(HERE, "..", "..", ".."))
NUT = os.path.join(SRC, "examples", "objaverse_nut.obj")
COMFY_TYPES = {"INT", "FLOAT", "STRING", "BOOLEAN"}


def load_custom_node_package():
    """The folder imported as ComfyUI's loader does: a package named after the folder."""
    folder = os.path.join(HERE, "..")
    spec = importlib.util.spec_from_file_location("treemesh_comfyui", os.path.join(folder, "__init__.py"),
                                                  submodule_search_locations=[folder])
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def nodes():
    return load_custom_node_package()


def test_every_node_follows_the_custom_node_conventions(nodes):
    assert set(nodes.NODE_CLASS_MAPPINGS) == set(nodes.NODE_DISPLAY_NAME_MAPPINGS)
    assert len(nodes.NODE_CLASS_MAPPINGS) == 4
    for name, cls in nodes.NODE_CLASS_MAPPINGS.items():
        spec = cls.INPUT_TYPES()
        assert set(spec) <= {"required", "optional"} and spec["required"], name
        inputs = {**spec["required"], **spec.get("optional", {})}
        for key, value in inputs.items():
            kind = value[0]
            # a widget type, a list of choices, or a type another node returns
            assert isinstance(kind, list) or kind in COMFY_TYPES or kind.startswith("TREEMESH_"), (name, key)
            if isinstance(kind, list):
                assert value[1]["default"] in kind, (name, key)
        fn = getattr(cls(), cls.FUNCTION)
        params = inspect.signature(fn).parameters
        assert set(params) == set(inputs), (name, set(params) ^ set(inputs))
        for key in spec.get("optional", {}):
            assert params[key].default is None, (name, key)
        assert isinstance(cls.RETURN_TYPES, tuple) and len(cls.RETURN_NAMES) == len(cls.RETURN_TYPES)
        assert cls.CATEGORY == "treemesh"
    produced = {t for cls in nodes.NODE_CLASS_MAPPINGS.values() for t in cls.RETURN_TYPES}
    consumed = {v[0] for cls in nodes.NODE_CLASS_MAPPINGS.values()
                for part in cls.INPUT_TYPES().values() for v in part.values() if isinstance(v[0], str)}
    assert {t for t in consumed if t.startswith("TREEMESH_")} <= produced  # every custom type has a source
    assert nodes.NODE_CLASS_MAPPINGS["TreeMeshSaveMesh"].OUTPUT_NODE


def test_a_graph_from_mesh_to_saved_mesh(nodes, tmp_path, monkeypatch):
    monkeypatch.setenv("TREEMESH_COMFYUI_OUTPUT", str(tmp_path))
    m = nodes.NODE_CLASS_MAPPINGS
    (model,) = m["TreeMeshLoadModel"]().load("", "bf16")
    assert model["path"].endswith("model.tmw") and model["info"]["valid"]
    (points,) = m["TreeMeshPointCloudFromMesh"]().sample(NUT, 4096, 3)
    assert points.shape == (4096, 3) and points.dtype == np.float32
    V, F = treemesh.read_mesh(NUT)
    assert treemesh.chamfer(points, treemesh.sample_points(V, F, 4096, seed=9)) < 0.01  # on the nut
    mesh, info = m["TreeMeshGenerate"]().generate(model, points, seed=1, samples=2, top_k=10, temperature=0.0,
                                                  max_faces=40, up="model")
    info = json.loads(info)
    assert len(mesh["F"]) == 40 and info["faces"] == 40 and info["stop_reason"] == "max-faces"
    assert info["settings"]["best_of"] == 2 and info["seed"] in (1, 2) and info["chamfer_to_points"] > 0
    # --keep-frame: the result lies where the points lie (the nut's frame, not the unit cube)
    lo, hi = points.min(axis=0), points.max(axis=0)
    pad = 0.05 * np.linalg.norm(hi - lo)
    assert (mesh["V"] >= lo - pad).all() and (mesh["V"] <= hi + pad).all()
    # the same inputs give the same mesh; another temperature and top-k reach the command
    again, _ = m["TreeMeshGenerate"]().generate(model, points, 1, 2, 10, 0.0, 40, "model")
    assert np.array_equal(again["V"], mesh["V"]) and np.array_equal(again["F"], mesh["F"])
    _, hot = m["TreeMeshGenerate"]().generate(model, points, 1, 1, 0, 0.6, 10, "z")
    hot = json.loads(hot)["settings"]
    assert (hot["top_k"], hot["up"], hot["best_of"]) == (0, "z", 0)
    result = m["TreeMeshSaveMesh"]().save(mesh, "treemesh/nut", "glb")
    path = result["result"][0]
    assert path == os.path.join(str(tmp_path), "treemesh", "nut_00001.glb") and result["ui"]["text"] == [path]
    V2, F2 = treemesh.read_mesh(path)
    assert len(F2) == 40 and np.allclose(V2, mesh["V"], atol=1e-6)
    assert m["TreeMeshSaveMesh"]().save(mesh, "treemesh/nut", "obj")["result"][0].endswith("nut_00001.obj")
    assert m["TreeMeshSaveMesh"]().save(mesh, "treemesh/nut", "glb")["result"][0].endswith("nut_00002.glb")
    # a point cloud of the generated mesh, through the optional input
    (again_points,) = m["TreeMeshPointCloudFromMesh"]().sample("", 500, 0, mesh=mesh)
    assert again_points.shape == (500, 3)


def test_bad_input_is_named(nodes, tmp_path, monkeypatch):
    monkeypatch.setenv("TREEMESH_COMFYUI_OUTPUT", str(tmp_path))
    m = nodes.NODE_CLASS_MAPPINGS
    with pytest.raises(ValueError, match="^mesh_file: give a mesh file or connect a mesh"):
        m["TreeMeshPointCloudFromMesh"]().sample("", 100, 0)
    with pytest.raises(ValueError, match="^model: .*config.json: not a weights file"):
        m["TreeMeshLoadModel"]().load(os.path.join(SRC, "models", "default", "config.json"), "bf16")
    model = {"path": os.path.join(SRC, "models", "default", "model.tmw"), "dtype": "bf16", "info": {}}
    with pytest.raises(ValueError, match=r"^points: expected N by 3"):
        m["TreeMeshGenerate"]().generate(model, np.zeros((5, 2), np.float32), 0, 1, 10, 0.0, 5, "model")
    with pytest.raises(ValueError, match="^filename_prefix: .* leaves the output folder"):
        m["TreeMeshSaveMesh"]().save({"V": np.zeros((3, 3)), "F": np.array([[0, 1, 2]], np.int32)}, "../x", "obj")
