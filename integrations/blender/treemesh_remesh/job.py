"""One `treemesh generate` run in a child process, without Blender: what the operator starts,
polls from its timer, reads back and cancels. Kept apart from bpy so that it reads plainly and
runs under any Python."""
import json
import os
import shutil
import signal
import subprocess
import tempfile


def treemesh_cli(configured=""):
    """The treemesh command: the add-on's preference, else $TREEMESH_CLI, else the one on PATH."""
    path = configured or os.environ.get("TREEMESH_CLI") or shutil.which("treemesh")
    if not path:
        raise RuntimeError("the treemesh command was not found: set it in the add-on's preferences, or put it on PATH")
    return path


def write_obj(path, vertices, triangles):
    """A plain OBJ of vertices (x, y, z) and triangles (0-based corner indices)."""
    with open(path, "w") as f:
        for v in vertices:
            f.write(f"v {v[0]:.9g} {v[1]:.9g} {v[2]:.9g}\n")
        for t in triangles:
            f.write(f"f {t[0] + 1} {t[1] + 1} {t[2] + 1}\n")


def write_xyz(path, points):
    with open(path, "w") as f:
        for p in points:
            f.write(f"{p[0]:.9g} {p[1]:.9g} {p[2]:.9g}\n")


def read_obj(path):
    """(vertices, faces) of an OBJ that treemesh wrote: `v` and `f` lines (v, v/t, v/t/n)."""
    vertices, faces = [], []
    with open(path) as f:
        for line in f:
            parts = line.split()
            if not parts:
                continue
            if parts[0] == "v":
                vertices.append(tuple(float(x) for x in parts[1:4]))
            elif parts[0] == "f":
                faces.append(tuple(int(p.split("/")[0]) - 1 for p in parts[1:]))
    return vertices, faces


class GenerateJob:
    """`treemesh generate` on a mesh (vertices + triangles) or a point cloud (vertices only),
    in the coordinates given (--keep-frame), started at once in a temporary folder."""

    def __init__(self, vertices, triangles, cli="", model="", seed=0, samples=1, temperature=0.0, top_k=10,
                 max_faces=0, up="z"):
        if not vertices:
            raise ValueError("vertices: the object has none")
        self.folder = tempfile.mkdtemp(prefix="treemesh-blender-")
        source = os.path.join(self.folder, "input.obj" if triangles else "input.xyz")
        if triangles:
            write_obj(source, vertices, triangles)
        else:
            write_xyz(source, vertices)
        self.output = os.path.join(self.folder, "output.obj")
        self.command = [treemesh_cli(cli), "generate", source, "-o", self.output, "--seed", str(int(seed)),
                        "--top-k", str(int(top_k)), "--max-faces", str(int(max_faces)), "--up", up,
                        "--keep-frame", "--json"]
        if model:
            self.command += ["--model", model]
        if samples > 1:
            self.command += ["--best-of", str(int(samples))]
        if temperature > 0:
            self.command += ["--temperature", repr(float(temperature))]
        self._stderr = open(os.path.join(self.folder, "stderr.txt"), "w+")
        self._stdout = open(os.path.join(self.folder, "stdout.txt"), "w+")
        self.process = subprocess.Popen(self.command, stdout=self._stdout, stderr=self._stderr, text=True)
        self.progress = "starting"

    def poll(self):
        """None while it runs (self.progress: its last progress line), else its exit status."""
        self._stderr.seek(0)
        lines = [l for l in self._stderr.read().splitlines() if l.startswith("faces ")]
        if lines:
            self.progress = lines[-1]
        return self.process.poll()

    def result(self):
        """(vertices, faces, info) of a finished run; RuntimeError with its last error line."""
        if self.process.returncode != 0:
            self._stderr.seek(0)
            lines = self._stderr.read().strip().splitlines()
            raise RuntimeError(f"treemesh generate failed ({self.process.returncode}): {lines[-1] if lines else ''}")
        self._stdout.seek(0)
        info = json.loads(self._stdout.read())
        vertices, faces = read_obj(self.output)
        return vertices, faces, info

    def cancel(self):
        """Stops the run (SIGTERM, then SIGKILL after 5 s)."""
        if self.process.poll() is None:
            self.process.send_signal(signal.SIGTERM)
            try:
                self.process.wait(5)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait()

    def close(self):
        self.cancel()
        self._stderr.close()
        self._stdout.close()
        shutil.rmtree(self.folder, ignore_errors=True)
