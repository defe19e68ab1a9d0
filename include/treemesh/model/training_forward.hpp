#pragma once
// The training forward of spec section 5: a batch of decoder sequences with their
// quantized vertices and point clouds -> CE_z + CE_y + CE_x (+ 0.001 * latent L2).
#include <array>
#include <vector>

#include <torch/types.h>

#include "treemesh/mesh/mesh.hpp"
#include "treemesh/model/treemeshgpt.hpp"
#include "treemesh/token/tree_sequence.hpp"

namespace treemesh {

// One training example. `sequence` is what the model is trained on, normally
// to_training_sequence(to_decoder_sequence(traversal)) (already cut after the last vertex,
// ending in EOS). Inputs: SOS = (-1, -1), SOS2(a) = (a, -1), edge (u, v); targets vertex
// index, kStop (-1) or kEos (-2). vertices: the mesh's quantized (x, y, z) positions.
struct TrainingExample {
  DecoderSequence sequence;
  std::vector<IVec3> vertices;
  std::vector<std::array<float, 3>> points;  // the point cloud, [N, 3] in [-0.5, 0.5]
};

// Tensors of a padded batch (right padding; padded positions are SOS inputs excluded
// from every loss term; the causal mask keeps real positions from seeing them).
struct TrainingBatch {
  torch::Tensor kind;       // [B, N] int64 InputKind
  torch::Tensor u_q, v_q;   // [B, N, 3] int64 quantized positions of the input's vertices
  torch::Tensor positions;  // [N] int64, 0..N-1
  torch::Tensor target_z;   // [B, N] int64: class 0..Q-1, Q = STOP, Q+1 = EOS, -100 = pad
  torch::Tensor target_y, target_x;  // [B, N] int64: class, or -100 where not a vertex
  torch::Tensor force_z, force_y;    // [B, N] int64: teacher-forcing classes (clamped)
  torch::Tensor points;     // [B, P, 3] float
  int64_t positions_counted = 0;  // non-pad positions (z loss denominator)
  int64_t vertex_positions = 0;   // positions with a vertex target (y, x denominators)
};

// Builds the padded batch. Throws Error naming the example and position of a bad input
// or target (vertex index out of range, unknown pair). All examples must have the same
// number of points. [O(B N)]
TrainingBatch make_training_batch(const std::vector<const TrainingExample*>& examples, int quant_bits);

struct LossParts {
  torch::Tensor total;      // ce + 0.001 * latent_l2 (what the reference optimizes)
  torch::Tensor ce;         // z + y + x
  torch::Tensor z, y, x;    // mean cross-entropies
  torch::Tensor latent_l2;  // mean over queries of the squared norm of the 64-d latents
  torch::Tensor hidden;     // [B, N, D] decoder outputs (after the final norm)
  int64_t positions = 0, vertex_positions = 0;
};

constexpr double kLatentL2Weight = 0.001;

// Full teacher-forced forward. [O(depth (M+N)^2 D)]
LossParts training_forward(TreeMeshGPTImpl& model, const TrainingBatch& batch);

}  // namespace treemesh
