"""ComfyUI nodes for treemesh: load a model, sample a point cloud from a mesh, generate an
artist mesh from it, save the mesh.

Mesh I/O and sampling run in ComfyUI's process (treemesh's _core extension, no LibTorch).
Generation runs the installed `treemesh` command in a child process: ComfyUI has PyPI's torch
loaded, and treemesh's LibTorch extension (Debian's LibTorch) cannot share a process with it
(measured: importing it after torch 2.11 aborts with std::system_error, before it crashes at
torch's import). The child is stopped when ComfyUI's queue is cancelled.

Types passed between the nodes: TREEMESH_MODEL (a dict: path, dtype and what inspect-model
says of it), TREEMESH_POINTS (float32 numpy N by 3) and TREEMESH_MESH (a dict: V float64,
F int32, info).
"""
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time

import numpy as np
import treemesh

CATEGORY = "treemesh"
MAX_SEED = 2**32 - 1


def treemesh_cli():
    """The `treemesh` command: $TREEMESH_CLI, else the one on PATH."""
    path = os.environ.get("TREEMESH_CLI") or shutil.which("treemesh")
    if not path:
        raise RuntimeError("treemesh nodes: the `treemesh` command is not on PATH (install treemesh, or set TREEMESH_CLI)")
    return path


def _comfy(module):
    """A ComfyUI module (comfy.model_management, folder_paths, ...), or None outside ComfyUI."""
    try:
        return __import__(module, fromlist=["_"])
    except ImportError:
        return None


def _input_path(path):
    """`path` as given, or relative to ComfyUI's input folder when it is there."""
    folder_paths = _comfy("folder_paths")
    if folder_paths and not os.path.isabs(path):
        candidate = os.path.join(folder_paths.get_input_directory(), path)
        if os.path.exists(candidate):
            return candidate
    return path


def default_model_path():
    """The model `treemesh generate` uses without --model ($TREEMESH_MODEL, the installed
    bundled model, the source tree's), asked of treemesh.default_model() in a child process
    because it may load LibTorch."""
    r = subprocess.run([sys.executable, "-c", "import treemesh; print(treemesh.default_model()[0])"],
                       capture_output=True, text=True)
    if r.returncode != 0:
        raise RuntimeError(f"treemesh nodes: no default model: {r.stderr.strip().splitlines()[-1] if r.stderr.strip() else r.returncode}")
    return r.stdout.strip()


class TreeMeshLoadModel:
    """Resolves and checks a weights file: empty is the bundled (default) model."""

    @classmethod
    def INPUT_TYPES(cls):
        return {"required": {
            "model": ("STRING", {"default": "", "multiline": False,
                                 "tooltip": "a .tmw, .safetensors or .pt file, or 7bit / 9bit / hf:ORG/REPO/FILE; empty: the bundled model"}),
            "dtype": (["bf16", "fp32", "int8"], {"default": "bf16"}),
        }}

    RETURN_TYPES = ("TREEMESH_MODEL",)
    RETURN_NAMES = ("model",)
    FUNCTION = "load"
    CATEGORY = CATEGORY

    def load(self, model, dtype):
        path = model.strip() or default_model_path()
        if os.path.exists(_input_path(path)):
            path = os.path.abspath(_input_path(path))
            r = subprocess.run([treemesh_cli(), "inspect-model", "--json", path], capture_output=True, text=True)
            if r.returncode != 0:
                raise ValueError(f"model: {r.stderr.strip().removeprefix('treemesh: error: ')}")
            info = json.loads(r.stdout)
            if not info["valid"]:
                raise ValueError(f"model: {path} is not a treemesh model: {info['verdict']}")
        else:  # 7bit, 9bit, an address: the CLI fetches it on first use
            info = {}
        return ({"path": path, "dtype": dtype, "info": info},)


class TreeMeshPointCloudFromMesh:
    """Points sampled uniformly by area on a mesh file (or a TREEMESH_MESH)."""

    @classmethod
    def INPUT_TYPES(cls):
        return {
            "required": {
                "mesh_file": ("STRING", {"default": "", "tooltip": "OBJ, PLY, STL, OFF, glTF/GLB, FBX, ... (relative: ComfyUI's input folder)"}),
                "points": ("INT", {"default": 8192, "min": 64, "max": 1_000_000,
                                   "tooltip": "generation takes the model's own count of them"}),
                "seed": ("INT", {"default": 0, "min": 0, "max": MAX_SEED}),
            },
            "optional": {"mesh": ("TREEMESH_MESH", {"tooltip": "used instead of mesh_file when connected"})},
        }

    RETURN_TYPES = ("TREEMESH_POINTS",)
    RETURN_NAMES = ("points",)
    FUNCTION = "sample"
    CATEGORY = CATEGORY

    def sample(self, mesh_file, points, seed, mesh=None):
        if mesh is not None:
            V, F = mesh["V"], mesh["F"]
        elif mesh_file.strip():
            V, F = treemesh.read_mesh(_input_path(mesh_file.strip()))
        else:
            raise ValueError("mesh_file: give a mesh file or connect a mesh")
        return (treemesh.sample_points(V, F, int(points), seed=int(seed)).astype(np.float32),)


class TreeMeshGenerate:
    """An artist mesh from a point cloud, by `treemesh generate` in a child process; the
    result is in the points' own frame (--keep-frame)."""

    @classmethod
    def INPUT_TYPES(cls):
        return {"required": {
            "model": ("TREEMESH_MODEL",),
            "points": ("TREEMESH_POINTS",),
            "seed": ("INT", {"default": 0, "min": 0, "max": MAX_SEED}),
            "samples": ("INT", {"default": 1, "min": 1, "max": 16,
                                "tooltip": "decode this many seeds together and keep the one nearest the points (best-of)"}),
            "top_k": ("INT", {"default": 10, "min": 0, "max": 130, "tooltip": "0: all"}),
            "temperature": ("FLOAT", {"default": 0.0, "min": 0.0, "max": 4.0, "step": 0.05,
                                      "tooltip": "0: treemesh's schedule (1 at component starts, 0.7 / 0.5 / 0.2 at pops)"}),
            "max_faces": ("INT", {"default": 0, "min": 0, "max": 100_000, "tooltip": "0: no limit"}),
            "up": (["model", "y", "z"], {"default": "model", "tooltip": "the points' up axis (model: already in the model's frame)"}),
        }}

    RETURN_TYPES = ("TREEMESH_MESH", "STRING")
    RETURN_NAMES = ("mesh", "info")
    FUNCTION = "generate"
    CATEGORY = CATEGORY

    def generate(self, model, points, seed, samples, top_k, temperature, max_faces, up):
        points = np.asarray(points, dtype=np.float32)
        if points.ndim != 2 or points.shape[1] != 3 or len(points) == 0:
            raise ValueError(f"points: expected N by 3 coordinates, got shape {points.shape}")
        with tempfile.TemporaryDirectory(prefix="treemesh-comfyui-") as tmp:
            cloud, out = os.path.join(tmp, "points.npy"), os.path.join(tmp, "mesh.obj")
            np.save(cloud, points)
            cmd = [treemesh_cli(), "generate", cloud, "-o", out, "--model", model["path"], "--dtype", model["dtype"],
                   "--seed", str(int(seed)), "--top-k", str(int(top_k)), "--max-faces", str(int(max_faces)),
                   "--keep-frame", "--json"]
            if samples > 1:
                cmd += ["--best-of", str(int(samples))]
            if temperature > 0:
                cmd += ["--temperature", repr(float(temperature))]
            if up != "model":
                cmd += ["--up", up]
            info = json.loads(run_interruptible(cmd, total_faces=int(max_faces)))
            V, F = treemesh.read_mesh(out)
        return ({"V": V, "F": F, "info": info}, json.dumps(info))


def run_interruptible(cmd, total_faces=0):
    """Runs cmd, returns its stdout; stops it when ComfyUI's queue is cancelled and shows its
    progress lines ("faces N | ...") on ComfyUI's progress bar when total_faces is known."""
    mm, utils = _comfy("comfy.model_management"), _comfy("comfy.utils")
    bar = utils.ProgressBar(total_faces) if utils and total_faces > 0 else None
    with tempfile.TemporaryFile("w+") as out, tempfile.TemporaryFile("w+") as err:
        proc = subprocess.Popen(cmd, stdout=out, stderr=err, text=True)
        seen = 0
        while proc.poll() is None:
            time.sleep(0.1)
            if mm and mm.processing_interrupted():
                proc.terminate()
                proc.wait()
                mm.throw_exception_if_processing_interrupted()
            if bar:
                err.seek(seen)
                for line in err.read().splitlines():
                    if line.startswith("faces "):
                        bar.update_absolute(min(int(line.split()[1]), total_faces))
                seen = err.tell()
        out.seek(0)
        err.seek(0)
        if proc.returncode != 0:
            lines = err.read().strip().splitlines()
            raise RuntimeError(f"treemesh generate failed ({proc.returncode}): {lines[-1] if lines else ''}")
        return out.read()


class TreeMeshSaveMesh:
    """Writes a mesh into ComfyUI's output folder as PREFIX_00001.glb (or .obj, .ply)."""

    @classmethod
    def INPUT_TYPES(cls):
        return {"required": {
            "mesh": ("TREEMESH_MESH",),
            "filename_prefix": ("STRING", {"default": "treemesh/mesh"}),
            "format": (["glb", "obj", "ply"], {"default": "glb"}),
        }}

    RETURN_TYPES = ("STRING",)
    RETURN_NAMES = ("path",)
    FUNCTION = "save"
    CATEGORY = CATEGORY
    OUTPUT_NODE = True

    def save(self, mesh, filename_prefix, format):
        folder_paths = _comfy("folder_paths")
        root = folder_paths.get_output_directory() if folder_paths else os.environ.get("TREEMESH_COMFYUI_OUTPUT", "output")
        prefix = os.path.normpath(os.path.join(root, filename_prefix))
        if not prefix.startswith(os.path.normpath(root) + os.sep):
            raise ValueError(f"filename_prefix: '{filename_prefix}' leaves the output folder")
        os.makedirs(os.path.dirname(prefix), exist_ok=True)
        n = 1
        while os.path.exists(f"{prefix}_{n:05d}.{format}"):
            n += 1
        path = f"{prefix}_{n:05d}.{format}"
        treemesh.write_mesh(path, mesh["V"], mesh["F"])
        return {"ui": {"text": [path]}, "result": (path,)}


NODE_CLASS_MAPPINGS = {
    "TreeMeshLoadModel": TreeMeshLoadModel,
    "TreeMeshPointCloudFromMesh": TreeMeshPointCloudFromMesh,
    "TreeMeshGenerate": TreeMeshGenerate,
    "TreeMeshSaveMesh": TreeMeshSaveMesh,
}
NODE_DISPLAY_NAME_MAPPINGS = {
    "TreeMeshLoadModel": "Load treemesh model",
    "TreeMeshPointCloudFromMesh": "Point cloud from mesh (treemesh)",
    "TreeMeshGenerate": "Generate mesh (treemesh)",
    "TreeMeshSaveMesh": "Save mesh (treemesh)",
}
