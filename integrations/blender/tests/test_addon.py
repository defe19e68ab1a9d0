"""The add-on in a real Blender, headless: `blender -b --factory-startup --python-exit-code 1
--python integrations/blender/tests/test_addon.py` (ctest integrations.blender). It enables
the add-on as Blender installs it, makes meshes, runs the operator with the bundled model
(TREEMESH_CLI names the command), and checks the new objects; then a run is cancelled.
Prints "N passed, 0 failed" at the end; any failure raises, so Blender exits 1."""
import os
import sys
import time
import traceback

import addon_utils
import bpy

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, ".."))  # the folder that holds the add-on package, as scripts/addons does


def fresh_scene():
    bpy.ops.wm.read_factory_settings(use_empty=True)
    addon_utils.enable("treemesh_remesh", default_set=True, handle_error=None)
    assert hasattr(bpy.context.scene, "treemesh"), "the add-on did not register"


def test_remesh_a_mesh_beside_it():
    fresh_scene()
    bpy.ops.mesh.primitive_monkey_add(location=(0, 0, 0))
    source = bpy.context.active_object
    source.name = "Suzanne"
    s = bpy.context.scene.treemesh
    s.seed, s.samples, s.max_faces, s.up = 3, 2, 40, "z"
    before = set(bpy.data.objects)
    assert bpy.ops.object.treemesh_remesh() == {"FINISHED"}
    new = list(set(bpy.data.objects) - before)
    assert len(new) == 1, new
    obj = new[0]
    assert obj.name == f"Suzanne treemesh seed {obj['treemesh_seed']} best-of 2", obj.name
    assert obj["treemesh_seed"] in (3, 4) and obj["treemesh_best_of"] == 2
    assert len(obj["treemesh_model_sha256"]) == 64 and obj["treemesh_model"].endswith("model.tmw")
    # the cap holds: 40 faces when generation hit it, fewer only when the model stopped itself
    # (which one depends on the bundled weights)
    faces, stop = len(obj.data.polygons), obj["treemesh_stop_reason"]
    assert (stop == "max-faces" and faces == 40) or (stop == "eos" and 0 < faces < 40), (stop, faces)
    assert all(len(p.vertices) == 3 for p in obj.data.polygons)
    # beside the original: the result is in Suzanne's frame (keep-frame), moved along +X
    xs = [(obj.matrix_world @ v.co).x for v in obj.data.vertices]
    src_x = [v.co.x for v in source.data.vertices]
    assert min(xs) > max(src_x) - 0.2 * (max(src_x) - min(src_x)), (min(xs), max(src_x))
    zs = [v.co.z for v in obj.data.vertices]
    src_z = [v.co.z for v in source.data.vertices]
    assert min(src_z) - 0.2 < min(zs) and max(zs) < max(src_z) + 0.2  # the same height: Z stayed up
    assert obj.users_collection[0] == source.users_collection[0]


def test_remesh_a_point_cloud_object():
    fresh_scene()
    # a point cloud: the vertices of a subdivided UV sphere, without its faces
    bpy.ops.mesh.primitive_uv_sphere_add(segments=48, ring_count=24, radius=1.0)
    sphere = bpy.context.active_object
    points = [tuple(v.co) for v in sphere.data.vertices]
    mesh = bpy.data.meshes.new("cloud")
    mesh.from_pydata(points, [], [])
    cloud = bpy.data.objects.new("cloud", mesh)
    bpy.context.scene.collection.objects.link(cloud)
    bpy.data.objects.remove(sphere)
    bpy.context.view_layer.objects.active = cloud
    s = bpy.context.scene.treemesh
    s.seed, s.max_faces = 0, 30
    assert bpy.ops.object.treemesh_remesh() == {"FINISHED"}
    obj = bpy.data.objects["cloud treemesh seed 0"]
    assert len(obj.data.polygons) == 30


def test_cancel_stops_the_command():
    from treemesh_remesh import job
    fresh_scene()
    bpy.ops.mesh.primitive_monkey_add()
    from treemesh_remesh import world_geometry
    vertices, triangles = world_geometry(bpy.context, bpy.context.active_object)
    j = job.GenerateJob(vertices, triangles, seed=0, max_faces=0)  # no limit: it would run for a while
    time.sleep(1.0)
    assert j.poll() is None, "finished before it could be cancelled"
    start = time.time()
    j.close()
    assert j.process.returncode is not None and time.time() - start < 6
    assert not os.path.exists(j.folder)


def test_bad_settings_are_reported():
    fresh_scene()
    bpy.ops.mesh.primitive_cube_add()
    bpy.context.scene.treemesh.model = "/nonexistent/model.tmw"
    before = len(bpy.data.objects)
    try:
        bpy.ops.object.treemesh_remesh()
        raise AssertionError("a missing model was not reported")
    except RuntimeError as e:  # how bpy.ops hands on an operator's ERROR report
        assert "treemesh generate failed (1)" in str(e) and "/nonexistent/model.tmw: cannot open" in str(e), e
        assert len(str(e).strip().splitlines()) == 1, e
    assert len(bpy.data.objects) == before


def main():
    tests = [(n, f) for n, f in sorted(globals().items()) if n.startswith("test_") and callable(f)]
    failed = 0
    for name, fn in tests:
        start = time.time()
        try:
            fn()
            print(f"PASS {name} ({time.time() - start:.1f} s)")
        except Exception:
            failed += 1
            print(f"FAIL {name}")
            traceback.print_exc()
    print(f"{len(tests) - failed} passed, {failed} failed")
    if failed:
        raise SystemExit(1)


main()
