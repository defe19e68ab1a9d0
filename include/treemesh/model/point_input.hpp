#pragma once
// The model's input point cloud: read a point cloud (.xyz, or a .ply without faces) or
// sample a mesh (uniformly by area, or farthest-point sampling of a dense uniform sample),
// optionally after meshoptimizer decimation; normalized as the reference's inference prep
// (center the bounding box, diagonal 1, clip to [-0.5, 0.5]).
// Surface sampling itself is mesh/sampling.hpp's.
#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "treemesh/mesh/mesh.hpp"

namespace treemesh {

using Point3f = std::array<float, 3>;

// meshoptimizer simplification to about `target_faces` faces (no-op if already below).
// Vertices are welded first. [O(F log F)]
Mesh decimate(const Mesh& m, int64_t target_faces);

// Reads .xyz (x y z per line; more columns ignored) or a PLY whose face count is zero
// (ascii or binary_little_endian, float or double x/y/z). Throws Error "PATH: ...".
std::vector<Point3f> read_point_cloud(const std::string& path);
// True if PATH is a point cloud (.xyz, or .ply with no faces).
bool is_point_cloud_file(const std::string& path);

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
