// The generation pipeline of every front-end.
#include "treemesh/nn/generation_pipeline.hpp"

#include "treemesh/error.hpp"
#include "treemesh/eval/metrics.hpp"
#include "treemesh/mesh/formats/format_table.hpp"
#include "treemesh/mesh/sampling.hpp"
#include "treemesh/nn/treemeshgpt.hpp"

namespace treemesh {

LoadedModel load_inference_model(const std::string& spec, const std::string& dtype, torch::Device device) {
  if (dtype != "bf16" && dtype != "fp32" && dtype != "int8")
    fail("dtype must be 'bf16', 'fp32' or 'int8', got '{}'", dtype);
  LoadOptions o;
  o.device = device;
  o.dtype = dtype == "fp32" ? torch::kFloat : torch::kBFloat16;
  LoadedModel loaded = load_model_spec(spec, o);
  if (dtype == "int8") quantize_for_decoding(*loaded.model);
  return loaded;
}

std::string decoding_dtype(const std::string& dtype, const LoadedModel& m) {
  return dtype == "bf16" && m.int8_tensors > 0 ? "int8" : dtype;
}

double chamfer_to_points(const Mesh& m, const std::vector<Point3f>& cloud) {
  std::vector<Vec3> pts;
  pts.reserve(cloud.size());
  for (auto& p : cloud) pts.push_back({p[0], p[1], p[2]});
  const std::vector<Vec3> on_mesh = sample_surface_points(m, int64_t(pts.size()), 0);
  return 0.5 * (eval::mean_nearest_distance(on_mesh, pts) + eval::mean_nearest_distance(pts, on_mesh));
}

std::vector<GeneratedMesh> generate_from_points(TreeMeshGPTImpl& model, const std::vector<Point3f>& points,
                                                const MeshGenerationOptions& opt) {
  if (points.empty()) fail("generate: no input points");
  std::vector<Point3f> copy(points);
  auto t = torch::from_blob(copy.data(), {int64_t(copy.size()), 3}, torch::kFloat).clone();
  GenerateOptions g = opt.generate;
  if (opt.best_of > 0) g.samples = opt.best_of;
  std::vector<GenerateResult> results = generate_meshes(model, t, g);
  std::vector<GeneratedMesh> out;
  for (size_t k = 0; k < results.size(); ++k) {
    GeneratedMesh m;
    m.sample = int64_t(k);
    m.mesh = assemble_output(results[k].mesh);  // the model's frame
    m.result = std::move(results[k]);
    out.push_back(std::move(m));
  }
  if (opt.best_of > 0) {  // the paper's best-of-N: the sample nearest the points, in the model's frame
    int64_t best = -1;
    for (GeneratedMesh& m : out) {
      if (m.mesh.F.empty()) continue;
      m.chamfer_to_points = chamfer_to_points(m.mesh, points);
      if (best < 0 || m.chamfer_to_points < out[size_t(best)].chamfer_to_points) best = m.sample;
    }
    std::vector<GeneratedMesh> chosen;
    if (best >= 0) chosen.push_back(std::move(out[size_t(best)]));
    out = std::move(chosen);
  }
  for (GeneratedMesh& m : out) {
    if (m.mesh.F.empty()) continue;
    if (opt.fix_normals) m.orient = fix_normals(m.mesh);
    if (opt.keep_frame)
      for (Vec3& v : m.mesh.V) v = opt.frame.to_input(v);
    turn_up(m.mesh, opt.model_up, opt.input_up);  // back to the input's up axis
  }
  return out;
}

}  // namespace treemesh
