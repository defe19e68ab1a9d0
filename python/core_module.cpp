// treemesh._core: the core library (no LibTorch) for Python, numpy in and out.
// Arrays going out are the C++ vectors themselves, moved into a capsule that numpy frees
// (no copy); arrays coming in are read in place when they are C-contiguous of the right
// dtype (else numpy converts once) and copied into the C++ mesh structs. Every call that
// does real work releases the GIL. Errors: treemesh::Error becomes ValueError (bad input)
// or OSError (file functions), with the C++ message.
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <array>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <string>
#include <vector>

#include "treemesh/error.hpp"
#include "treemesh/eval/metrics.hpp"
#include "treemesh/eval/triangle_bvh.hpp"
#include "treemesh/mesh/halfedge.hpp"
#include "treemesh/mesh/io.hpp"
#include "treemesh/mesh/mesh.hpp"
#include "treemesh/mesh/quantize.hpp"
#include "treemesh/mesh/sampling.hpp"
#include "treemesh/token/tree_sequence.hpp"
#include "treemesh/version.hpp"
#include "array_args.hpp"

namespace py = pybind11;
using namespace treemesh;

namespace {

using python::raise;
using python::rows_to_numpy;
using python::to_numpy;

// Runs f without the GIL; a treemesh::Error becomes `type` (ValueError / OSError) once the
// GIL is held again. f must not touch Python objects. [O(f)]
template <typename F>
auto without_gil(PyObject* type, F&& f) -> decltype(f()) {
  std::string message;
  {
    py::gil_scoped_release release;
    try {
      return f();
    } catch (const Error& e) {
      message = e.what();
    }
  }
  raise(type, message);
}

// V (#V by 3 floats) and F (#F by 3 integers) as a Mesh: finite, every corner a row of V.
// [O(V + F)]
Mesh mesh_of(const py::handle& V, const py::handle& F) { return python::checked_mesh(V, F, "V", "F"); }

// True when V holds integers: a mesh already on the quantization grid. [O(1)]
bool is_integer_array(const py::handle& V) {
  py::array a = py::array::ensure(V);
  return a && (a.dtype().kind() == 'i' || a.dtype().kind() == 'u');
}

// The `normalize` argument: True / "training", "inference", False / "none". [O(1)]
NormalizeMode normalize_mode(const py::object& normalize) {
  if (py::isinstance<py::bool_>(normalize)) return normalize.cast<bool>() ? NormalizeMode::Training : NormalizeMode::None;
  if (py::isinstance<py::str>(normalize)) {
    const std::string s = normalize.cast<std::string>();
    if (s == "training") return NormalizeMode::Training;
    if (s == "inference") return NormalizeMode::Inference;
    if (s == "none") return NormalizeMode::None;
  }
  raise(PyExc_ValueError, "normalize must be True, False, 'training', 'inference' or 'none', got " +
                              std::string(py::str(py::repr(normalize))));
}

// What prepare/tokenize work on: the quantized, cleaned and sorted mesh and its report.
struct Prepared {
  QuantMesh q;
  CleanReport report;
  Topology topology;
};

// V float: normalized (as `mode`), quantized, cleaned, sorted; V integer: already on the
// grid, cleaned and sorted. Throws Error. [O(V log V + F log F)]
Prepared prepare_core(Mesh m, std::vector<IVec3> grid, bool on_grid, int bits, NormalizeMode mode) {
  if (bits < 5 || bits > 10) fail("bits = {} is outside 5..10", bits);
  Prepared p;
  if (on_grid) {
    QuantMesh g;
    g.bits = bits;
    g.V = std::move(grid);
    g.F = std::move(m.F);
    const int32_t top = (1 << bits) - 1;
    for (size_t i = 0; i < g.V.size(); ++i)
      for (int32_t c : g.V[i])
        if (c < 0 || c > top) fail("V[{}] has grid coordinate {}, outside 0..{} of {} bits", i, c, top, bits);
    validate(g);
    p.q = clean_and_sort(g, &p.report);
  } else {
    validate(m);
    if (mode == NormalizeMode::None)
      for (size_t i = 0; i < m.V.size(); ++i)
        for (double c : m.V[i])
          if (c < -0.5 - 1e-9 || c > 0.5 + 1e-9)
            fail("normalize=False needs coordinates in [-0.5, 0.5]; vertex {} has {}", i, c);
    normalize(m, mode);
    p.q = quantize_and_clean(m, bits, &p.report);
  }
  if (p.q.F.empty())
    fail("no faces left after quantizing to {} bits and cleaning ({} degenerate, {} duplicate)", bits, p.report.degenerate_faces,
         p.report.duplicate_faces);
  p.topology = analyze_topology(p.q);
  return p;
}

// prepare_core on Python arguments: converted with the GIL, prepared without it.
// [O(V log V + F log F)]
Prepared prepare_from_python(const py::handle& V, const py::handle& F, int bits, const py::object& normalize) {
  const bool on_grid = is_integer_array(V);
  Mesh m;
  std::vector<IVec3> grid;
  if (on_grid) {
    grid = python::int_rows<3>(V, "V");
    m.F = python::int_rows<3>(F, "F");
    python::check_corners(m.F, grid.size(), "F", "V");
  } else {
    m = mesh_of(V, F);
  }
  const NormalizeMode mode = normalize_mode(normalize);
  return without_gil(PyExc_ValueError,
                     [&] { return prepare_core(std::move(m), std::move(grid), on_grid, bits, mode); });
}

// What `treemesh inspect --json` reports about the preparation, as a dict. [O(issues)]
py::dict report_dict(const Prepared& p) {
  py::dict removed;
  removed["merged_vertices"] = p.report.merged_vertices;
  removed["unreferenced_vertices"] = p.report.unreferenced_vertices;
  removed["degenerate_faces"] = p.report.degenerate_faces;
  removed["duplicate_faces"] = p.report.duplicate_faces;
  py::dict r;
  r["input"] = py::dict(py::arg("vertices") = p.report.input_vertices, py::arg("faces") = p.report.input_faces);
  r["cleaned"] = py::dict(py::arg("vertices") = p.q.V.size(), py::arg("faces") = p.q.F.size());
  r["removed"] = removed;
  r["components"] = p.topology.components;
  r["boundary_loops"] = p.topology.boundary_loops;
  r["boundary_edges"] = p.topology.boundary_edges;
  r["closed"] = p.topology.closed;
  r["tokenizable"] = p.topology.tokenizable();
  py::list reasons;
  for (const auto& i : p.topology.issues) reasons.append(i.message);
  r["reasons"] = reasons;
  return r;
}

// {'inputs': n by 2, 'targets': n}, the vectors moved into numpy. [O(1)]
py::dict sequence_dict(DecoderSequence&& s) {
  py::dict d;
  d["inputs"] = rows_to_numpy(std::move(s.inputs));
  d["targets"] = to_numpy(std::move(s.targets));
  return d;
}

// Faces from the arguments of detokenize: decode_targets, or decode_sequence when inputs
// are given too. Never throws; problems come back in the result. [O(n)]
DecodeResult decode_any(const std::vector<int32_t>& targets, const std::vector<EdgeIn>* inputs, int32_t num_vertices) {
  if (!inputs) return decode_targets(targets, num_vertices);
  DecoderSequence s;
  s.targets = targets;
  s.inputs = *inputs;
  return decode_sequence(s, num_vertices);
}

}  // namespace

PYBIND11_MODULE(_core, m) {
  m.doc() = "treemesh core: mesh I/O, preparation, the tree tokenizer, sampling and metrics (no LibTorch)";
  m.attr("__version__") = kVersion;
  m.attr("STOP") = kStop;
  m.attr("EOS") = kEos;
  // pybind11 before 2.12 reads numpy 2's dtype descriptors at the old offsets: arrays come out
  // wrong, silently. __init__.py refuses that pairing with this.
  m.attr("_pybind11_version") = py::make_tuple(PYBIND11_VERSION_MAJOR, PYBIND11_VERSION_MINOR);

  m.def(
      "read_mesh",
      [](const std::string& path) {
        std::error_code ec;
        if (!std::filesystem::exists(path, ec)) {
          PyErr_SetString(PyExc_FileNotFoundError, (path + ": no such file").c_str());
          throw py::error_already_set();
        }
        Mesh mesh = without_gil(PyExc_OSError, [&] { return read_mesh(path); });
        return py::make_tuple(rows_to_numpy(std::move(mesh.V)), rows_to_numpy(std::move(mesh.F)));
      },
      py::arg("path"),
      "Reads a mesh file (OBJ, PLY, STL, OFF, glTF/GLB, FBX, ... and the game formats) as\n"
      "(V float64 #V by 3, F int32 #F by 3). Raises OSError (FileNotFoundError when missing).");

  m.def(
      "write_mesh",
      [](const std::string& path, const py::handle& V, const py::handle& F) {
        Mesh mesh = mesh_of(V, F);
        without_gil(PyExc_ValueError, [&] { validate(mesh); return 0; });
        without_gil(PyExc_OSError, [&] { write_mesh(mesh, path); return 0; });
      },
      py::arg("path"), py::arg("V"), py::arg("F"),
      "Writes V (#V by 3) and F (#F by 3) as .obj, .ply or .glb (by the extension), atomically.");

  m.def(
      "prepare",
      [](const py::handle& V, const py::handle& F, int bits, const py::object& normalize) {
        Prepared p = prepare_from_python(V, F, bits, normalize);
        py::dict report = report_dict(p);
        return py::make_tuple(rows_to_numpy(std::move(p.q.V)), rows_to_numpy(std::move(p.q.F)), report);
      },
      py::arg("V"), py::arg("F"), py::arg("bits") = 7, py::arg("normalize") = true,
      "Normalizes, quantizes to `bits`, cleans and sorts a mesh as the reference does.\n"
      "Returns (Vq int32 #V by 3 grid coordinates, F int32 #F by 3, report), the report being\n"
      "what `treemesh inspect` prints: removed vertices and faces, components, boundary, closed,\n"
      "tokenizable and why not. V given as integers is taken as already on the grid.\n"
      "normalize: True ('training', the reference's), 'inference', or False ('none': V must lie\n"
      "in [-0.5, 0.5]).");

  m.def(
      "tokenize",
      [](const py::handle& V, const py::handle& F, int bits, const py::object& normalize) {
        Prepared p = prepare_from_python(V, F, bits, normalize);
        struct Out {
          Traversal t;
          DecoderSequence decoder, training;
        };
        Out o = without_gil(PyExc_ValueError, [&] {
          Out r;
          r.t = encode_traversal(p.q);
          r.decoder = to_decoder_sequence(r.t);
          r.training = to_training_sequence(r.decoder);
          return r;
        });
        py::list comps;
        for (auto& c : o.t.components) {
          py::dict d;
          d["inputs"] = rows_to_numpy(std::move(c.inputs));
          d["targets"] = to_numpy(std::move(c.targets));
          comps.append(d);
        }
        py::dict out;
        out["bits"] = bits;
        out["vertices"] = rows_to_numpy(std::move(p.q.V));
        out["faces"] = rows_to_numpy(std::move(p.q.F));
        out["components"] = comps;
        out["decoder"] = sequence_dict(std::move(o.decoder));
        out["training"] = sequence_dict(std::move(o.training));
        return out;
      },
      py::arg("V"), py::arg("F"), py::arg("bits") = 7, py::arg("normalize") = true,
      "Tokenizes a mesh (prepared as `prepare` does) into the reference's tree sequence:\n"
      "  components: per connected component {'inputs': int32 k by 2, 'targets': int32 k}, the\n"
      "              raw traversal, exactly the reference's create_io_sequence output;\n"
      "  decoder:    {'inputs' n by 2, 'targets' n}, SOS / SOS2 steps per component and EOS\n"
      "              (SOS = (-1, -1), SOS2(a) = (a, -1); targets: vertex, STOP -1, EOS -2);\n"
      "  training:   the decoder sequence cut after the last face, EOS at the next position;\n"
      "  vertices, faces: the quantized mesh the indices refer to; bits.\n"
      "Raises ValueError when the mesh cannot be tokenized (a non-manifold edge or vertex).");

  m.def(
      "detokenize",
      [](const py::handle& targets, int64_t num_vertices, const py::object& inputs, const py::object& vertices, int bits,
         bool strict) {
        std::vector<int32_t> t = python::int_vector(targets, "targets");
        std::vector<EdgeIn> in;
        const bool with_inputs = !inputs.is_none();
        if (with_inputs) {
          in = python::int_rows<2>(inputs, "inputs");
          if (in.size() != t.size())
            raise(PyExc_ValueError, "inputs has " + std::to_string(in.size()) + " rows, targets " + std::to_string(t.size()));
        }
        std::vector<IVec3> grid;
        if (!vertices.is_none()) {
          grid = python::int_rows<3>(vertices, "vertices");
          if (num_vertices < 0) num_vertices = int64_t(grid.size());
          if (num_vertices != int64_t(grid.size()))
            raise(PyExc_ValueError, "num_vertices is " + std::to_string(num_vertices) + " but vertices has " +
                                        std::to_string(grid.size()) + " rows");
          if (bits < 5 || bits > 10) raise(PyExc_ValueError, "bits = " + std::to_string(bits) + " is outside 5..10");
          const int32_t top = (1 << bits) - 1;
          for (size_t i = 0; i < grid.size(); ++i)
            for (size_t k = 0; k < 3; ++k)
              if (grid[i][k] < 0 || grid[i][k] > top)
                raise(PyExc_ValueError, "vertices[" + std::to_string(i) + ", " + std::to_string(k) + "] = " +
                                            std::to_string(grid[i][k]) + " is outside the grid 0.." + std::to_string(top) +
                                            " of " + std::to_string(bits) + " bits");
        }
        if (num_vertices < 0 || num_vertices > INT32_MAX)
          raise(PyExc_ValueError, "num_vertices must be given (0..2^31-1) or come from vertices");
        DecodeResult r;
        {
          py::gil_scoped_release release;
          r = decode_any(t, with_inputs ? &in : nullptr, int32_t(num_vertices));
        }
        if (strict && !r.ok()) raise(PyExc_ValueError, "detokenize: " + r.problems.front());
        py::list problems;
        for (const auto& p : r.problems) problems.append(p);
        py::array_t<int32_t> faces = rows_to_numpy(std::move(r.faces));
        if (grid.empty() && vertices.is_none()) return py::make_tuple(faces, problems);
        std::vector<Vec3> V(grid.size());
        for (size_t i = 0; i < grid.size(); ++i)
          for (int k = 0; k < 3; ++k) V[i][size_t(k)] = dequantize_coord(grid[i][size_t(k)], bits);
        return py::make_tuple(rows_to_numpy(std::move(V)), faces, problems);
      },
      py::arg("targets"), py::arg("num_vertices") = -1, py::arg("inputs") = py::none(), py::arg("vertices") = py::none(),
      py::arg("bits") = 7, py::arg("strict") = true,
      "Decodes targets (the decoder sequence's, or a model's output) back to faces with the\n"
      "tree rules; with `inputs` the inputs are checked against the rules too. Garbage never\n"
      "crashes: strict=True raises ValueError with the first problem, strict=False returns\n"
      "what decoded so far with the list of problems. Returns (F, problems), or with\n"
      "`vertices` (grid coordinates, #V by 3) (V float64 dequantized, F, problems).");

  m.def(
      "sample_points",
      [](const py::handle& V, const py::handle& F, int64_t n, uint64_t seed) {
        Mesh mesh = mesh_of(V, F);
        // as `eval --points`: 2^31 points would be 51 GB
        if (n < 0 || n > 10'000'000) raise(PyExc_ValueError, "n = " + std::to_string(n) + " is outside 0..10,000,000");
        std::vector<Vec3> pts = without_gil(PyExc_ValueError, [&] {
          validate(mesh);
          return sample_surface_points(mesh, n, seed);
        });
        return rows_to_numpy(std::move(pts));
      },
      py::arg("V"), py::arg("F"), py::arg("n"), py::arg("seed") = 0,
      "n points (float64 n by 3) uniformly distributed over the surface by area; the same seed\n"
      "gives the same points.");

  m.def(
      "chamfer",
      [](const py::handle& P, const py::handle& Q) {
        std::vector<Vec3> p = python::vec3_rows(P, "P"), q = python::vec3_rows(Q, "Q");
        if (p.empty() || q.empty()) raise(PyExc_ValueError, "chamfer: both point sets must be non-empty");
        python::check_finite(p, "P");
        python::check_finite(q, "Q");
        return without_gil(PyExc_ValueError, [&] {
          return 0.5 * (eval::mean_nearest_distance(p, q) + eval::mean_nearest_distance(q, p));
        });
      },
      py::arg("P"), py::arg("Q"),
      "Chamfer distance between point sets P and Q (n by 3): the mean Euclidean (not squared)\n"
      "distance to the nearest point of the other set, averaged over both directions.");

  m.def(
      "normal_consistency",
      [](const py::handle& V1, const py::handle& F1, const py::handle& V2, const py::handle& F2) {
        Mesh a = python::checked_mesh(V1, F1, "V1", "F1"), b = python::checked_mesh(V2, F2, "V2", "F2");
        auto r = without_gil(PyExc_ValueError, [&] {
          validate(a);
          validate(b);
          if (a.F.empty() || b.F.empty()) fail("normal_consistency: both meshes need faces");
          eval::TriangleBVH ta(a), tb(b);
          eval::NormalAgreement x = eval::normal_agreement(a, b, tb), y = eval::normal_agreement(b, a, ta);
          return std::array<double, 3>{0.5 * (x.mean + y.mean), 0.5 * (x.mean_abs + y.mean_abs), x.flipped_fraction};
        });
        return py::make_tuple(r[0], r[1], r[2]);
      },
      py::arg("V1"), py::arg("F1"), py::arg("V2"), py::arg("F2"),
      "Normal consistency of mesh 1 against mesh 2, as given (no normalization): for each face\n"
      "the cosine to the normal of the other mesh's face closest to its centroid, averaged per\n"
      "direction and over both. Returns (NC, |NC|, flipped fraction of mesh 1's faces).");

  m.def(
      "evaluate",
      [](const py::handle& V1, const py::handle& F1, const py::handle& V2, const py::handle& F2, int64_t points, uint64_t seed,
         const std::string& normalization) {
        Mesh a = python::checked_mesh(V1, F1, "V1", "F1"), b = python::checked_mesh(V2, F2, "V2", "F2");
        eval::EvalOptions o;
        o.points = points;
        o.seed = seed;
        eval::PairMetrics r = without_gil(PyExc_ValueError, [&] {
          if (points < 1 || points > 10'000'000) fail("points = {} is outside 1..10,000,000", points);
          o.normalization = eval::parse_normalization(normalization);
          validate(a);
          validate(b);
          return eval::evaluate_pair(a, b, o);
        });
        py::dict d;
        d["chamfer"] = r.chamfer;
        d["chamfer_surface"] = r.chamfer_surface;
        d["nc"] = r.nc;
        d["abs_nc"] = r.abs_nc;
        d["flipped_fraction"] = r.flipped_fraction;
        d["points"] = r.points;
        d["normalization"] = eval::to_string(r.normalization);
        return d;
      },
      py::arg("V1"), py::arg("F1"), py::arg("V2"), py::arg("F2"), py::arg("points") = 100000, py::arg("seed") = 20250101,
      py::arg("normalization") = "independent",
      "The metrics of `treemesh eval` for a predicted mesh (1) against a reference (2):\n"
      "chamfer (sampled, not squared), chamfer_surface, nc, abs_nc, flipped_fraction, after\n"
      "the normalization named ('independent', 'reference', 'generation' or 'none').");
}
