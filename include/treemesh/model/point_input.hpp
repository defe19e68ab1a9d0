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
#include "treemesh/mesh/quantize.hpp"
#include "treemesh/mesh/up_axis.hpp"

namespace treemesh {

// How an input was normalized (mesh/quantize.hpp's frame; for --keep-frame).
using InputFrame = NormalizeFrame;

// Center the bounding box, scale the diagonal to 1 (v / (diag + 1e-6)), clip: normalize()'s
// Inference mode on points; returns the frame it used. [O(n)]
InputFrame normalize_points_for_inference(std::vector<Point3f>& pts);

enum class PointSampling { Uniform, Fps };

struct PointInputOptions {
  int64_t points = 8192;
  PointSampling sampling = PointSampling::Uniform;
  int64_t decimate_faces = 0;  // 0 = no decimation
  bool lock_border = false;    // decimation keeps boundary vertices
  uint64_t seed = 0;
  // false (generate --no-normalize): a point cloud is used exactly as given and a mesh is
  // sampled as it stands, as the reference's generate(pc) takes its argument. [frame: identity]
  bool normalize = true;
  // The input's up axis and the model's (ModelConfig::up): the input is turned from one to
  // the other before it is normalized. Equal (the default): taken as it is.
  UpAxis input_up = UpAxis::Z, model_up = UpAxis::Z;
};

struct InputPoints {
  std::vector<Point3f> points;   // #points, normalized
  InputFrame frame;              // how the input was normalized (after turning it to model_up)
  int64_t input_faces = -1;      // faces of the input mesh (-1: a point cloud)
  int64_t decimated_faces = -1;  // faces after decimation (-1: not decimated)
};

// The whole input preparation of `treemesh generate`. [O(file + points)]
InputPoints prepare_input_points(const std::string& path, const PointInputOptions& opt);
// The same for a mesh in memory (as read): turned, normalized, decimated, sampled. [O(F + points)]
InputPoints prepare_mesh_points(Mesh m, const PointInputOptions& opt);

}  // namespace treemesh
