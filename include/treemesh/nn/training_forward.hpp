#pragma once
// The training forward of spec section 5: a batch of decoder sequences with their
// quantized vertices and point clouds -> CE_z + CE_y + CE_x (+ 0.001 * latent L2).
#include <array>
#include <vector>

#include <torch/types.h>

#include "treemesh/mesh/mesh.hpp"
#include "treemesh/nn/treemeshgpt.hpp"
#include "treemesh/token/target_kind.hpp"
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
  torch::Tensor target_kind;  // [B, N] int64 TargetKind, -1 = pad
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
  torch::Tensor nll_z, nll_y, nll_x;  // [B, N] fp32 per-position NLL, 0 where not counted
  // with ForwardOptions::keep_logits: [B, N, Q+2] / [B, N, Q] / [B, N, Q] fp32 logits (y and
  // x given the teacher-forced z and y)
  torch::Tensor logits_z, logits_y, logits_x;
  int64_t positions = 0, vertex_positions = 0;
};

constexpr double kLatentL2Weight = 0.001;

// How the decoder's attention is computed: skipping the masked (prefix x sequence) block
// (the default), or over the full square with a mask (the reference path, for tests and
// `bench train --attention full`). Both give the same numbers up to rounding.
enum class TrainingAttention { Split, FullMask };

// The point cloud each example is conditioned on: its own; the previous example's in the
// batch (example b reads example b-1's, cyclically; needs B >= 2); or none (zero latents).
// The last two measure how much a model reads the point cloud.
enum class CloudInput { Own, Rolled, Zero };

// Wall seconds per phase of the forward, accumulated over calls.
struct ForwardPhases {
  double encoder_s = 0;  // point encoder and prefix adapter
  double embed_s = 0;    // input embeddings
  double decoder_s = 0;  // decoder layers
  double heads_s = 0;    // the three heads and the cross-entropies
};

struct ForwardOptions {
  TrainingAttention attention = TrainingAttention::Split;
  CloudInput cloud = CloudInput::Own;
  ForwardPhases* phases = nullptr;  // when set, phase times are added to it
  bool keep_logits = false;         // LossParts keeps the heads' logits (score --dump)
  // The decode path instead of one forward (score --decode; B = 1): the prefill into a KV
  // cache, then per position the input embedding, one cache step and the heads, each through
  // the kernels generation runs (the GEMVs, int8 ones under --dtype int8): the numbers
  // generate sees, teacher-forced. [O(N) steps]
  bool decode = false;
};

// Full teacher-forced forward. [O(depth (M^2 + N (M+N)) D)]
LossParts training_forward(TreeMeshGPTImpl& model, const TrainingBatch& batch, const ForwardOptions& options = {});

// NLL sums by target kind over a batch: for each kind, the positions and the summed z, y
// and x NLL (y and x are 0 for STOP and EOS, which have no vertex). [O(B N)]
struct TargetKindSums {
  double count[kTargetKinds] = {}, z[kTargetKinds] = {}, y[kTargetKinds] = {}, x[kTargetKinds] = {};
  void add(const LossParts& parts, const TrainingBatch& batch);
  double mean(int kind) const;  // (z + y + x) / count of the kind, 0 when empty
  double per_position() const;  // (z + y + x) / count over every kind, NaN when empty
};

}  // namespace treemesh
