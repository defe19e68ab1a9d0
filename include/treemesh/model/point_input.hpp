#pragma once
// The model's input point cloud: read a point cloud (.xyz, or a .ply without faces; the
// readers are the core library's, mesh/formats/point_cloud.hpp) or sample a mesh
// (uniformly by area, or farthest-point sampling of a dense uniform sample), optionally
// after meshoptimizer decimation; normalized as the reference's inference prep (center the
// bounding box, diagonal 1, clip to [-0.5, 0.5]).
// Surface sampling itself is mesh/sampling.hpp's.
#include <cstdint>
#include <string>
#include <vector>

#include "treemesh/mesh/formats/point_cloud.hpp"
#include "treemesh/mesh/mesh.hpp"

namespace treemesh {

// meshoptimizer simplification to about `target_faces` faces (no-op if already below).
// Vertices are welded first. [O(F log F)]
Mesh decimate(const Mesh& m, int64_t target_faces);

// Center the bounding box, scale the diagonal to 1 (v / (diag + 1e-6)), clip. [O(n)]
void normalize_points_for_inference(std::vector<Point3f>& pts);

enum class PointSampling { Uniform, Fps };

struct PointInputOptions {
  int64_t points = 8192;
  PointSampling sampling = PointSampling::Uniform;
  int64_t decimate_faces = 0;  // 0 = no decimation
  uint64_t seed = 0;
};

// The whole input preparation of `treemesh generate`. [O(file + points)]
std::vector<Point3f> prepare_input_points(const std::string& path, const PointInputOptions& opt);

}  // namespace treemesh
