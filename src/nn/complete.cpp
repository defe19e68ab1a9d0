// Completion and region remeshing over generate_meshes.
#include "treemesh/nn/complete.hpp"

#include "treemesh/error.hpp"
#include "treemesh/eval/triangle_bvh.hpp"
#include "treemesh/mesh/formats/format_table.hpp"
#include "treemesh/mesh/region.hpp"

namespace treemesh {

namespace {

// The mesh in the model's frame: turned to its up axis, then normalized as the points were.
Mesh to_model_frame(Mesh m, const CompletionOptions& opt) {
  turn_up(m, opt.input_up, opt.model_up);
  for (Vec3& v : m.V) v = opt.frame.from_input(v);
  return m;
}

std::vector<CompletionSample> run(TreeMeshGPTImpl& model, const Mesh& partial, const torch::Tensor& points,
                                  const CompletionOptions& opt,
                                  const std::function<bool(const std::array<Vec3, 3>&)>& keep_face) {
  const ForcedPrefix prefix = completion_prefix(to_model_frame(partial, opt), model.config().quant_bits);
  GenerateOptions g = opt.generate;
  g.prefix = &prefix;
  std::vector<GenerateResult> results = generate_meshes(model, points, g);
  auto to_input = [&opt](const Vec3& v) {
    std::vector<Vec3> one{opt.frame.to_input(v)};
    turn_up(one, opt.model_up, opt.input_up);
    return one[0];
  };
  std::vector<CompletionSample> out;
  for (GenerateResult& r : results) {
    CompletionSample s;
    s.joined = join_completion(partial, prefix, r.mesh, to_input, keep_face);
    s.result = std::move(r);
    out.push_back(std::move(s));
  }
  return out;
}

}  // namespace

std::vector<CompletionSample> complete_mesh(TreeMeshGPTImpl& model, const Mesh& partial, const torch::Tensor& points,
                                            const CompletionOptions& opt) {
  return run(model, partial, points, opt, {});
}

std::vector<CompletionSample> remesh_region(TreeMeshGPTImpl& model, const Mesh& mesh,
                                            const std::vector<uint8_t>& region, const torch::Tensor& points,
                                            const CompletionOptions& opt) {
  if (region.size() != mesh.F.size()) fail("remesh: {} region flags for {} faces", region.size(), mesh.F.size());
  size_t n = 0;
  for (uint8_t r : region) n += r != 0;
  if (n == 0) fail("remesh: the region has no faces");
  if (n == mesh.F.size()) fail("remesh: the region is the whole mesh (use generate)");
  const Mesh kept = select_faces(mesh, region, false), removed = select_faces(mesh, region, true);
  // in the model frame, where keep_face sees the new faces
  const eval::TriangleBVH near_removed(to_model_frame(removed, opt)), near_kept(to_model_frame(kept, opt));
  auto keep_face = [&](const std::array<Vec3, 3>& t) {
    Vec3 c{0, 0, 0};
    for (const Vec3& p : t)
      for (int k = 0; k < 3; ++k) c[k] += p[k] / 3.0;
    return near_removed.closest(c).distance2 <= near_kept.closest(c).distance2;
  };
  return run(model, kept, points, opt, keep_face);
}

}  // namespace treemesh
