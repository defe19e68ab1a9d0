#include "treemesh/eval/metrics.hpp"

#include <cmath>
#include <limits>

#include <nanoflann.hpp>

#include "treemesh/error.hpp"
#include "treemesh/mesh/sampling.hpp"
#include "treemesh/mesh/vec3.hpp"

namespace treemesh::eval {
using namespace treemesh::vec3;

namespace {
struct PointCloudAdaptor {
  const std::vector<Vec3>& pts;
  size_t kdtree_get_point_count() const { return pts.size(); }
  double kdtree_get_pt(size_t i, size_t dim) const { return pts[i][dim]; }
  template <class Box>
  bool kdtree_get_bbox(Box&) const { return false; }
};
using KdTree = nanoflann::KDTreeSingleIndexAdaptor<
    nanoflann::L2_Simple_Adaptor<double, PointCloudAdaptor>, PointCloudAdaptor, 3>;

// Mean distance from samples of one mesh to the exact surface of the other. [O(N log F)]
double mean_surface_distance(const std::vector<Vec3>& from, const TriangleBVH& to) {
  double sum = 0.0;
  for (const Vec3& p : from) sum += std::sqrt(to.closest(p).distance2);
  return from.empty() ? 0.0 : sum / static_cast<double>(from.size());
}
}  // namespace

Normalization parse_normalization(const std::string& name) {
  if (name == "independent") return Normalization::Independent;
  if (name == "reference") return Normalization::Reference;
  if (name == "generation") return Normalization::Generation;
  if (name == "none") return Normalization::None;
  fail("unknown normalization '{}' (expected independent, reference, generation or none)", name);
}

std::string to_string(Normalization n) {
  switch (n) {
    case Normalization::Independent: return "independent";
    case Normalization::Reference: return "reference";
    case Normalization::Generation: return "generation";
    case Normalization::None: return "none";
  }
  return "?";
}

BoxFrame box_frame(const Mesh& m) {
  BoxFrame fr;
  if (m.F.empty()) return fr;
  Vec3 lo{INFINITY, INFINITY, INFINITY}, hi{-INFINITY, -INFINITY, -INFINITY};
  for (const Face& f : m.F)
    for (int32_t v : f)
      for (int k = 0; k < 3; ++k) {
        lo[k] = std::min(lo[k], m.V[v][k]);
        hi[k] = std::max(hi[k], m.V[v][k]);
      }
  fr.center = mul(add(lo, hi), 0.5);
  fr.diagonal = norm(sub(hi, lo));
  return fr;
}

void apply_frame(Mesh& m, const BoxFrame& frame) {
  if (!(frame.diagonal > 0.0)) fail("cannot normalize: the mesh's bounding box has zero diagonal");
  for (Vec3& v : m.V) v = mul(sub(v, frame.center), 1.0 / frame.diagonal);
}

NormalAgreement normal_agreement(const Mesh& from, const Mesh& to, const TriangleBVH& to_tree) {
  NormalAgreement r;
  r.cosine.assign(from.F.size(), std::numeric_limits<double>::quiet_NaN());
  r.closest_face.assign(from.F.size(), -1);
  int64_t flipped = 0;
  for (size_t f = 0; f < from.F.size(); ++f) {
    const Face& t = from.F[f];
    Vec3 n = face_cross(from, t);
    double len = norm(n);
    if (!(len > 0.0)) continue;
    Vec3 centroid = mul(add(add(from.V[t[0]], from.V[t[1]]), from.V[t[2]]), 1.0 / 3.0);
    ClosestHit hit = to_tree.closest(centroid);
    r.closest_face[f] = hit.face;
    Vec3 m = face_cross(to, to.F[hit.face]);
    double mlen = norm(m);
    if (!(mlen > 0.0)) continue;  // closest face degenerate: no normal to compare
    double c = std::clamp(dot(n, m) / (len * mlen), -1.0, 1.0);
    r.cosine[f] = c;
    r.mean += c;
    r.mean_abs += std::abs(c);
    if (c < 0) ++flipped;
    ++r.counted;
  }
  if (r.counted > 0) {
    r.mean /= static_cast<double>(r.counted);
    r.mean_abs /= static_cast<double>(r.counted);
    r.flipped_fraction = static_cast<double>(flipped) / static_cast<double>(r.counted);
  }
  return r;
}

double mean_nearest_distance(const std::vector<Vec3>& from, const std::vector<Vec3>& to) {
  if (from.empty() || to.empty()) return 0.0;
  PointCloudAdaptor adaptor{to};
  KdTree tree(3, adaptor, nanoflann::KDTreeSingleIndexAdaptorParams(10));
  double sum = 0.0;
  for (const Vec3& p : from) {
    uint32_t index = 0;
    double d2 = 0.0;
    tree.knnSearch(p.data(), 1, &index, &d2);
    sum += std::sqrt(d2);
  }
  return sum / static_cast<double>(from.size());
}

std::pair<Mesh, Mesh> frame_pair(const Mesh& pred_in, const Mesh& ref_in, Normalization n) {
  Mesh pred = pred_in, ref = ref_in;
  switch (n) {
    case Normalization::Independent:
      apply_frame(pred, box_frame(pred));
      apply_frame(ref, box_frame(ref));
      break;
    case Normalization::Reference: {
      const BoxFrame fr = box_frame(ref);
      apply_frame(pred, fr);
      apply_frame(ref, fr);
      break;
    }
    case Normalization::Generation: {
      // Generations lie in [-0.5, 0.5]^3 (dequantized); reconstructions such as Poisson's may
      // overshoot the input's box a little. A vertex beyond 1 is no longer in that frame.
      constexpr double kLimit = 1.0;
      for (const Face& f : pred.F)
        for (int32_t v : f)
          for (int k = 0; k < 3; ++k)
            if (std::abs(pred.V[v][k]) > kLimit)
              fail("predicted mesh vertex {} lies far outside [-0.5, 0.5]^3 ({:.4g} on axis {}), so it is not in "
                   "the generation frame; use --normalize reference for a mesh in the reference's coordinates "
                   "(generate --keep-frame) or --normalize independent",
                   v, pred.V[v][k], "xyz"[k]);
      apply_frame(ref, box_frame(ref));
      break;
    }
    case Normalization::None: break;
  }
  return {std::move(pred), std::move(ref)};
}

PairMetrics evaluate_pair(const Mesh& pred_in, const Mesh& ref_in, const EvalOptions& options) {
  try {
    validate(pred_in);
  } catch (const Error& e) {
    fail("predicted mesh: {}", e.what());
  }
  try {
    validate(ref_in);
  } catch (const Error& e) {
    fail("reference mesh: {}", e.what());
  }
  if (pred_in.F.empty()) fail("predicted mesh has no faces");
  if (ref_in.F.empty()) fail("reference mesh has no faces");
  if (options.points < 1) fail("--points must be at least 1 (got {})", options.points);
  auto [pred, ref] = frame_pair(pred_in, ref_in, options.normalization);
  PairMetrics r;
  r.points = options.points;
  r.normalization = options.normalization;
  r.pred = compute_mesh_stats(pred);
  r.ref = compute_mesh_stats(ref);

  std::vector<Vec3> sp = sample_surface_points(pred, options.points, options.seed);
  std::vector<Vec3> sr = sample_surface_points(ref, options.points, options.seed);
  r.chamfer_pred_to_ref = mean_nearest_distance(sp, sr);
  r.chamfer_ref_to_pred = mean_nearest_distance(sr, sp);
  r.chamfer = 0.5 * (r.chamfer_pred_to_ref + r.chamfer_ref_to_pred);

  TriangleBVH pred_tree(pred), ref_tree(ref);
  r.chamfer_surface = 0.5 * (mean_surface_distance(sp, ref_tree) +
                             mean_surface_distance(sr, pred_tree));
  NormalAgreement a = normal_agreement(pred, ref, ref_tree);
  NormalAgreement b = normal_agreement(ref, pred, pred_tree);
  r.nc_pred_to_ref = a.mean;
  r.nc_ref_to_pred = b.mean;
  r.abs_nc_pred_to_ref = a.mean_abs;
  r.abs_nc_ref_to_pred = b.mean_abs;
  r.nc = 0.5 * (a.mean + b.mean);
  r.abs_nc = 0.5 * (a.mean_abs + b.mean_abs);
  r.flipped_fraction = a.flipped_fraction;
  return r;
}

}  // namespace treemesh::eval
