#include "treemesh/eval/comparison.hpp"

#include "treemesh/eval/mesh_stats.hpp"

namespace treemesh::eval {

namespace {
nlohmann::json count_legend(const MeshStats& s) {
  return {{"faces", s.faces}, {"vertices", s.vertices}, {"components", s.components},
          {"watertight", s.watertight ? "yes" : "no"}};
}
}  // namespace

std::vector<ViewPanel> comparison_panels(const std::vector<NamedMesh>& meshes, const std::optional<NamedMesh>& ref,
                                         const std::vector<Vec3>& points, const EvalOptions& options) {
  std::vector<ViewPanel> panels;
  if (!points.empty()) {
    ViewPanel p;
    p.name = "input points", p.is_points = true, p.points = points;
    p.legend = {{"points", points.size()}};
    panels.push_back(std::move(p));
  }
  if (ref) {
    ViewPanel r;
    r.name = ref->name + " (reference)", r.mesh = ref->mesh;
    r.legend = count_legend(compute_mesh_stats(ref->mesh));
    panels.push_back(std::move(r));
  }
  for (const NamedMesh& nm : meshes) {
    ViewPanel p;
    p.name = nm.name, p.mesh = nm.mesh;
    if (ref) {
      PairMetrics m = evaluate_pair(nm.mesh, ref->mesh, options);
      p.legend = count_legend(m.pred);
      p.legend["CD"] = m.chamfer;
      p.legend["NC"] = m.nc;
      p.legend["|NC|"] = m.abs_nc;
      p.legend["flipped %"] = 100.0 * m.flipped_fraction;
      // Flipped faces in the same frame evaluate_pair used.
      auto [pred, target] = frame_pair(nm.mesh, ref->mesh, options.normalization);
      NormalAgreement a = normal_agreement(pred, target, TriangleBVH(target));
      for (size_t f = 0; f < a.cosine.size(); ++f)
        if (a.cosine[f] < 0) p.flipped.push_back(static_cast<int32_t>(f));
    } else {
      p.legend = count_legend(compute_mesh_stats(nm.mesh));
    }
    panels.push_back(std::move(p));
  }
  return panels;
}

}  // namespace treemesh::eval
