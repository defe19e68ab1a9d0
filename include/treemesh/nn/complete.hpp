#pragma once
// Completion and region remeshing on a loaded model: the one implementation `treemesh
// complete`, `treemesh remesh` and Python's complete() / remesh() call.
//   complete: the partial mesh is put in the points' frame, tokenized and forced through the
//     decoder (token/completion.hpp); generation goes on from the tree state it leaves,
//     conditioned on the full object's point cloud; the new faces are joined onto the partial
//     as given.
//   remesh: the faces of a region are removed, the rest is completed from the whole mesh's
//     cloud, and of the new faces only those nearer the removed region than the kept surface
//     are kept.
#include <cstdint>
#include <vector>

#include <torch/types.h>

#include "treemesh/mesh/mesh.hpp"
#include "treemesh/mesh/quantize.hpp"
#include "treemesh/mesh/up_axis.hpp"
#include "treemesh/nn/generate.hpp"
#include "treemesh/token/completion.hpp"

namespace treemesh {

struct CompletionOptions {
  GenerateOptions generate;  // seed, samples, sampling, limits, progress, interrupt (prefix is set here)
  NormalizeFrame frame;      // how the points were normalized (InputPoints::frame)
  UpAxis input_up = UpAxis::Z, model_up = UpAxis::Z;
};

struct CompletionSample {
  JoinedMesh joined;      // in the partial's own frame
  GenerateResult result;  // the decode (result.forced_steps of its steps were forced)
};

// partial: the partial mesh as given (its frame is the points' input frame); points [N, 3]
// normalized as prepare_input_points gives them. -> one result per sample. Throws Error for a
// partial that cannot be tokenized or does not fit the model. [O(prefill + steps)]
std::vector<CompletionSample> complete_mesh(TreeMeshGPTImpl& model, const Mesh& partial, const torch::Tensor& points,
                                            const CompletionOptions& opt);

// mesh as given, region #F flags (mesh/region.hpp), points sampled on the whole mesh and
// normalized (prepare_mesh_points). A new face is kept when its centroid is at least as near
// the removed faces as the kept ones. Throws Error for an empty region or one that is the
// whole mesh. [O(prefill + steps + new faces log F)]
std::vector<CompletionSample> remesh_region(TreeMeshGPTImpl& model, const Mesh& mesh,
                                            const std::vector<uint8_t>& region, const torch::Tensor& points,
                                            const CompletionOptions& opt);

}  // namespace treemesh
