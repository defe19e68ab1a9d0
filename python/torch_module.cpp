// treemesh._torch: mesh generation from a point cloud for Python (treemesh.generate), the
// one part of the package that needs LibTorch. A separate extension so that `import
// treemesh` does not load LibTorch (about a second and a few hundred MB); treemesh.generate
// imports it on first use. Loaded models are kept per (file, dtype), so repeated calls do
// not reload. Loading and generation run without the GIL.
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>

#include <cmath>
#include <cstring>
#include <filesystem>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "treemesh/nn/device.hpp"
#include "treemesh/error.hpp"
#include "treemesh/mesh/formats/format_table.hpp"
#include "treemesh/mesh/orient.hpp"
#include "treemesh/mesh/region.hpp"
#include "treemesh/nn/complete.hpp"
#include "treemesh/nn/generate.hpp"
#include "treemesh/nn/generation_pipeline.hpp"
#include "treemesh/nn/model_weights.hpp"
#include "treemesh/model/point_input.hpp"
#include "treemesh/ckpt/model_lookup.hpp"
#include "treemesh/util/install_paths.hpp"
#include "array_args.hpp"

namespace py = pybind11;
using namespace treemesh;

namespace {

using python::raise;
using python::rows_to_numpy;

struct Cached {
  std::mutex run;  // one generation at a time per model (the KV cache is per call, but threads are shared)
  LoadedModel loaded;
};
std::mutex g_cache_mutex;
std::map<std::pair<std::string, std::string>, std::shared_ptr<Cached>> g_cache;

// The model for `spec` (a file or random:PRESET[:SEED]) in `dtype`, loaded once. [O(file)]
std::shared_ptr<Cached> model_for(const std::string& spec, const std::string& dtype) {
  std::lock_guard<std::mutex> lock(g_cache_mutex);
  auto& slot = g_cache[{spec, dtype}];
  if (!slot) {
    auto c = std::make_shared<Cached>();
    c->loaded = load_inference_model(spec, dtype);  // as the CLI's --dtype
    slot = c;
  }
  return slot;
}

// points (#points by 3 numbers, finite as float32) as Point3f rows (the GIL must be held).
// [O(points)]
std::vector<Point3f> points_from(const py::handle& points_obj) {
  auto a = py::array_t<float, py::array::c_style | py::array::forcecast>::ensure(
      python::numeric_array(points_obj, "points", 2, 3, true));
  if (!a) raise(PyExc_ValueError, "points: not convertible to float32");
  if (a.shape(0) < 1) raise(PyExc_ValueError, "points must be a non-empty #points by 3 float array, got 0 rows");
  std::vector<Point3f> pts(size_t(a.shape(0)));
  std::memcpy(pts.data(), a.data(), pts.size() * sizeof(Point3f));
  python::check_finite(pts, "points");  // a double beyond float's range arrives as inf
  return pts;
}

// A model argument that names a file must be a regular one: a folder, FIFO or device is an
// OSError before anything opens it (random:PRESET and missing names go to the loader, which
// says what it accepts). [O(1)]
void check_model_file(const std::string& spec) {
  if (spec.rfind("random:", 0) == 0) return;
  std::error_code ec;
  const auto st = std::filesystem::status(spec, ec);
  if (ec || st.type() == std::filesystem::file_type::not_found) {
    PyErr_SetString(PyExc_FileNotFoundError, ("model: " + spec + ": cannot open: no such file").c_str());
    throw py::error_already_set();
  }
  if (st.type() != std::filesystem::file_type::regular)
    raise(PyExc_OSError, "model: " + spec + " is not a regular file (" +
                             (st.type() == std::filesystem::file_type::directory ? "a folder"
                              : st.type() == std::filesystem::file_type::fifo    ? "a FIFO"
                                                                                 : "a device or socket") +
                             ")");
}

// The arguments every decoding call checks before it loads anything. [O(1)]
void check_decode_arguments(const std::string& model, const std::string& dtype, int64_t max_steps, int64_t max_faces,
                            int threads) {
  if (dtype != "bf16" && dtype != "fp32" && dtype != "int8")
    raise(PyExc_ValueError, "dtype must be 'bf16', 'fp32' or 'int8', got '" + dtype + "'");
  // the CLI's --max-steps / --max-faces range
  if (max_steps < 0 || max_faces < 0 || max_steps > 100'000'000 || max_faces > 100'000'000)
    raise(PyExc_ValueError, "max_steps and max_faces must be in 0..100,000,000");
  if (threads < 0 || threads > 4096) raise(PyExc_ValueError, "threads must be in 0..4096 (0: all cores)");
  check_model_file(model);
}

// A completion's result for Python: (V, F, info). [O(V + F)]
py::tuple completion_tuple(CompletionSample&& s) {
  py::dict seam;
  seam["open_edges"] = s.joined.seam.open_edges;
  seam["joined"] = s.joined.seam.joined;
  seam["still_open"] = s.joined.seam.still_open;
  seam["misoriented"] = s.joined.seam.misoriented;
  seam["non_manifold_edges"] = s.joined.seam.non_manifold;
  seam["manifold"] = s.joined.seam.manifold();
  py::dict info;
  info["kept_faces"] = s.joined.kept_faces;
  info["new_faces"] = s.joined.new_faces;
  info["dropped_faces"] = s.joined.dropped_faces;
  info["forced_steps"] = s.result.forced_steps;
  info["steps"] = s.result.steps;
  info["seconds"] = s.result.seconds;
  info["stop_reason"] = s.result.stop_reason;
  info["seam"] = seam;
  return py::make_tuple(rows_to_numpy(std::move(s.joined.mesh.V)), rows_to_numpy(std::move(s.joined.mesh.F)), info);
}

}  // namespace

PYBIND11_MODULE(_torch, m) {
  m.doc() = "treemesh generation (LibTorch); use treemesh.generate";

  m.def(
      "resolve_model",
      [](const std::string& given) {
        try {
          ModelChoice c = resolve_model(given);
          return py::make_tuple(c.path, c.source);
        } catch (const Error& e) {
          raise(PyExc_ValueError, e.what());
        }
      },
      py::arg("given") = "");

  m.def(
      "generate",
      [](const py::handle& points_obj, const std::string& model, uint64_t seed, int64_t samples, int64_t best_of,
         int64_t max_steps, int64_t max_faces, int top_k, double temperature, bool paper, double n_eos, bool greedy,
         bool ignore_eos, bool reference_resampling, const std::string& dtype, const std::string& up, bool normalize,
         bool fix, int threads) {
        std::vector<Point3f> pts = points_from(points_obj);
        check_decode_arguments(model, dtype, max_steps, max_faces, threads);
        if (samples < 1 || samples > kDecodeBatchRows || best_of < 0 || best_of > kDecodeBatchRows)
          raise(PyExc_ValueError, "samples and best_of must be at most " + std::to_string(kDecodeBatchRows));
        if (best_of > 0 && samples > 1) raise(PyExc_ValueError, "give samples or best_of, not both");
        if (!(temperature >= 0) || std::isinf(temperature))
          raise(PyExc_ValueError, "temperature must be positive and finite (0: the default schedule)");
        if (std::isinf(n_eos)) raise(PyExc_ValueError, "n_eos must be finite");
        std::string message;
        std::vector<GeneratedMesh> results;
        {
          py::gil_scoped_release release;
          try {
            if (threads > 0) init_torch_threads(threads);
            auto cached = model_for(model, dtype);
            std::lock_guard<std::mutex> lock(cached->run);
            LoadedModel& lm = cached->loaded;
            MeshGenerationOptions mo;
            mo.model_up = lm.config.up;
            mo.input_up = up.empty() ? mo.model_up : parse_up_axis(up);
            turn_up(pts, mo.input_up, mo.model_up);
            if (normalize) mo.frame = normalize_points_for_inference(pts);  // the reference's inference prep
            GenerateOptions& g = mo.generate;
            g.seed = seed;
            g.samples = samples;
            g.max_steps = max_steps;
            g.max_faces = max_faces;
            g.reference_resampling = reference_resampling;
            if (paper) g.sampling = SamplingParams::paper();
            if (top_k >= 0) g.sampling.top_k = top_k;
            if (temperature > 0) g.sampling.temperature = TemperatureSchedule::constant(temperature);
            if (!std::isnan(n_eos)) g.sampling.eos_bias_per_component = n_eos;
            g.sampling.greedy = greedy;
            g.sampling.ignore_eos = ignore_eos;
            g.sampling.validate();
            mo.best_of = best_of;
            mo.fix_normals = fix;
            results = generate_from_points(*lm.model, pts, mo);
          } catch (const Error& e) {
            message = e.what();
          }
        }
        if (!message.empty()) raise(PyExc_ValueError, message);
        py::list all;
        for (GeneratedMesh& r : results) {
          py::dict info;
          info["stop_reason"] = r.result.stop_reason;
          info["steps"] = r.result.steps;
          info["seconds"] = r.result.seconds;
          info["sample"] = r.sample;
          info["seed"] = seed + uint64_t(r.sample);
          if (r.chamfer_to_points >= 0) info["chamfer_to_points"] = r.chamfer_to_points;
          all.append(py::make_tuple(rows_to_numpy(std::move(r.mesh.V)), rows_to_numpy(std::move(r.mesh.F)), info));
        }
        if (samples > 1) return py::object(all);
        if (all.size() == 0) raise(PyExc_ValueError, "none of the " + std::to_string(best_of) + " samples generated faces");
        return py::object(all[0]);
      },
      py::arg("points"), py::arg("model"), py::arg("seed") = 0, py::arg("samples") = 1, py::arg("best_of") = 0,
      py::arg("max_steps") = 0, py::arg("max_faces") = 0, py::arg("top_k") = -1, py::arg("temperature") = 0.0,
      py::arg("paper") = false, py::arg("n_eos") = std::nan(""), py::arg("greedy") = false,
      py::arg("ignore_eos") = false, py::arg("reference_resampling") = false, py::arg("dtype") = "bf16",
      py::arg("up") = "", py::arg("normalize") = true, py::arg("fix_normals") = true, py::arg("threads") = 0);

  // complete(V, F, points, ...) and remesh(V, F, region, points, ...): nn/complete.hpp.
  m.def(
      "complete",
      [](const py::handle& V, const py::handle& F, const py::handle& points_obj, const py::handle& region_obj,
         const std::string& model, uint64_t seed, int64_t samples, int64_t max_steps, int64_t max_faces, int top_k,
         bool greedy, const std::string& dtype, const std::string& up, bool normalize, int threads) {
        Mesh mesh = python::checked_mesh(V, F, "V", "F");
        const bool remesh = !region_obj.is_none();
        std::vector<uint8_t> region;
        if (remesh) {
          const py::array_t<int64_t> r = python::int64_array(region_obj, "region", 0);
          region.assign(mesh.F.size(), 0);
          for (py::ssize_t i = 0; i < r.shape(0); ++i) {
            const int64_t f = r.at(i);
            if (f < 0 || f >= int64_t(mesh.F.size()))
              raise(PyExc_ValueError, "region[" + std::to_string(i) + "] = " + std::to_string(f) + " is not a face (" +
                                          std::to_string(mesh.F.size()) + " faces)");
            region[size_t(f)] = 1;
          }
        }
        std::vector<Point3f> pts;
        if (!points_obj.is_none()) {
          pts = points_from(points_obj);
        } else if (!remesh) {
          raise(PyExc_ValueError, "points: complete needs the whole object's points (None only for remesh)");
        }
        check_decode_arguments(model, dtype, max_steps, max_faces, threads);
        if (samples < 1 || samples > kDecodeBatchRows)
          raise(PyExc_ValueError, "samples must be in 1.." + std::to_string(kDecodeBatchRows));
        std::string message;
        std::vector<CompletionSample> results;
        {
          py::gil_scoped_release release;
          try {
            if (threads > 0) init_torch_threads(threads);
            auto cached = model_for(model, dtype);
            std::lock_guard<std::mutex> lock(cached->run);
            LoadedModel& lm = cached->loaded;
            CompletionOptions opt;
            opt.model_up = lm.config.up;
            opt.input_up = up.empty() ? opt.model_up : parse_up_axis(up);
            if (pts.empty()) {  // remesh without points: sampled on the whole mesh, as the CLI
              PointInputOptions pin;
              pin.seed = seed, pin.normalize = normalize, pin.points = lm.config.input_points;
              pin.input_up = opt.input_up, pin.model_up = opt.model_up;
              InputPoints in = prepare_mesh_points(mesh, pin);
              pts = std::move(in.points);
              opt.frame = in.frame;
            } else {
              turn_up(pts, opt.input_up, opt.model_up);
              if (normalize) opt.frame = normalize_points_for_inference(pts);
            }
            auto t = torch::from_blob(pts.data(), {int64_t(pts.size()), 3}, torch::kFloat).clone();
            GenerateOptions& g = opt.generate;
            g.seed = seed;
            g.samples = samples;
            g.max_steps = max_steps;
            g.max_faces = max_faces;
            g.sampling.greedy = greedy;
            if (top_k >= 0) g.sampling.top_k = top_k;
            g.sampling.validate();
            results = remesh ? remesh_region(*lm.model, mesh, region, t, opt) : complete_mesh(*lm.model, mesh, t, opt);
          } catch (const Error& e) {
            message = e.what();
          }
        }
        if (!message.empty()) raise(PyExc_ValueError, message);
        if (samples == 1) return py::object(completion_tuple(std::move(results.front())));
        py::list all;
        for (CompletionSample& r : results) all.append(completion_tuple(std::move(r)));
        return py::object(all);
      },
      py::arg("V"), py::arg("F"), py::arg("points"), py::arg("region"), py::arg("model"), py::arg("seed") = 0,
      py::arg("samples") = 1, py::arg("max_steps") = 0, py::arg("max_faces") = 0, py::arg("top_k") = -1,
      py::arg("greedy") = false, py::arg("dtype") = "bf16", py::arg("up") = "", py::arg("normalize") = true,
      py::arg("threads") = 0);
}
