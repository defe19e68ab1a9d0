#pragma once
// The generation pipeline every front-end runs (treemesh generate, Python's generate()):
// the model loaded by spec and dtype, then the points through generate_meshes, then the
// best-of choice, the normals fix, the frame and the up axis put back. The front-ends parse
// arguments, print and write files; nothing of the pipeline lives in them.
#include <cstdint>
#include <string>
#include <vector>

#include <torch/types.h>

#include "treemesh/mesh/formats/point_cloud.hpp"
#include "treemesh/mesh/mesh.hpp"
#include "treemesh/mesh/orient.hpp"
#include "treemesh/mesh/quantize.hpp"
#include "treemesh/mesh/up_axis.hpp"
#include "treemesh/nn/generate.hpp"
#include "treemesh/nn/model_weights.hpp"

namespace treemesh {

// The weights `spec` (a file or random:PRESET[:SEED]; ckpt/model_lookup.hpp's resolve_model gives
// one) for inference: dtype "bf16", "fp32", or "int8" (bf16 weights with int8 decode weights,
// one scale per row), on `device`. Throws Error. [O(file)]
LoadedModel load_inference_model(const std::string& spec, const std::string& dtype,
                                 torch::Device device = torch::kCPU);
// The dtype decoding runs: `dtype`, except "int8" for an int8 weights file loaded as bf16 (its
// int8 weights decode as stored). [O(1)]
std::string decoding_dtype(const std::string& dtype, const LoadedModel& m);

struct MeshGenerationOptions {
  GenerateOptions generate;  // generate.samples are decoded together (and all returned)
  int64_t best_of = 0;       // > 0: decode this many together, return the one nearest the points
  bool fix_normals = true;   // the reference's final trimesh fix_normals()
  bool keep_frame = false;   // map the result back to the input's coordinates (frame)
  NormalizeFrame frame;      // how the points were normalized (InputPoints::frame)
  UpAxis input_up = UpAxis::Z, model_up = UpAxis::Z;  // the result is turned back to input_up
};

struct GeneratedMesh {
  int64_t sample = 0;             // index among the samples decoded (seed = generate.seed + sample)
  Mesh mesh;                      // assembled, normals fixed, frame and up axis put back; empty: no faces
  GenerateResult result;          // the decode
  OrientReport orient;            // what fix_normals did
  double chamfer_to_points = -1;  // best-of's ranking (model frame), -1 when not ranked
};

// points: normalized, in the model's up axis (prepare_input_points / normalize_points_for_inference).
// -> every sample, or with best_of the nearest one alone (none when no sample made a face).
// [O(prefill + steps + best_of * points log points)]
std::vector<GeneratedMesh> generate_from_points(TreeMeshGPTImpl& model, const std::vector<Point3f>& points,
                                                const MeshGenerationOptions& opt);

// Chamfer distance (mean of both directions, not squared) between a mesh and a cloud, over as
// many surface samples as there are points (seed 0): best-of's ranking. [O(n log n)]
double chamfer_to_points(const Mesh& m, const std::vector<Point3f>& cloud);

}  // namespace treemesh
