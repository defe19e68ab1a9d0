// Input point clouds for generation.
#include "treemesh/model/point_input.hpp"

#include <algorithm>
#include <cmath>
#include <random>

#include "treemesh/error.hpp"
#include "treemesh/mesh/formats/format_table.hpp"
#include "treemesh/mesh/formats/point_cloud.hpp"
#include "treemesh/mesh/decimate.hpp"
#include "treemesh/mesh/io.hpp"
#include "treemesh/mesh/quantize.hpp"
#include "treemesh/mesh/sampling.hpp"
#include "treemesh/model/sampler.hpp"

namespace treemesh {

namespace {

// Farthest-point subset of `pts` (mesh/sampling.hpp's FPS on doubles). [O(n |pts|)]
std::vector<Point3f> fps_subset(const std::vector<Point3f>& pts, int64_t n) {
  std::vector<Vec3> v;
  v.reserve(pts.size());
  for (auto& p : pts) v.push_back({p[0], p[1], p[2]});
  std::vector<Point3f> out;
  for (int32_t i : farthest_point_sample(v, std::min<int64_t>(n, int64_t(v.size())))) out.push_back(pts[size_t(i)]);
  return out;
}

}  // namespace

InputFrame normalize_points_for_inference(std::vector<Point3f>& pts) {
  Mesh m;  // the one bounding-box normalization is normalize()'s
  m.V.reserve(pts.size());
  for (auto& p : pts) m.V.push_back({p[0], p[1], p[2]});
  const InputFrame f = normalize(m, NormalizeMode::Inference);
  for (size_t i = 0; i < pts.size(); ++i) pts[i] = {float(m.V[i][0]), float(m.V[i][1]), float(m.V[i][2])};
  return f;
}

InputPoints prepare_input_points(const std::string& path, const PointInputOptions& opt) {
  InputPoints in;
  std::vector<Point3f>& pts = in.points;
  if (is_point_cloud_file(path)) {
    pts = read_point_cloud(path);
    if (int64_t(pts.size()) > opt.points) {
      pts = opt.sampling == PointSampling::Fps ? fps_subset(pts, opt.points) : [&] {
        // uniform subset, deterministic for the seed
        std::vector<Point3f> sub(pts);
        Rng rng(opt.seed);
        for (size_t i = 0; i < size_t(opt.points); ++i) std::swap(sub[i], sub[i + size_t(rng.uniform() * double(sub.size() - i))]);
        sub.resize(size_t(opt.points));
        return sub;
      }();
    }
    turn_up(pts, opt.input_up, opt.model_up);
    if (opt.normalize) in.frame = normalize_points_for_inference(pts);
    return in;
  }
  return prepare_mesh_points(read_mesh(path), opt);
}

InputPoints prepare_mesh_points(Mesh m, const PointInputOptions& opt) {
  InputPoints in;
  std::vector<Point3f>& pts = in.points;
  in.input_faces = int64_t(m.F.size());
  turn_up(m, opt.input_up, opt.model_up);
  if (opt.normalize) in.frame = normalize(m, NormalizeMode::Inference);  // the reference normalizes before decimating
  if (opt.decimate_faces > 0) {
    if (int64_t(m.F.size()) > opt.decimate_faces) m = decimate_mesh(m, opt.decimate_faces, opt.lock_border);
    in.decimated_faces = int64_t(m.F.size());
  }
  const int64_t n = opt.sampling == PointSampling::Uniform ? opt.points : opt.points * 10;
  for (auto& p : sample_surface_points(m, n, opt.seed)) pts.push_back({float(p[0]), float(p[1]), float(p[2])});
  if (opt.sampling == PointSampling::Fps) pts = fps_subset(pts, opt.points);
  return in;
}

}  // namespace treemesh
