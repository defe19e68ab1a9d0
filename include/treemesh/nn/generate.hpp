#pragma once
// Mesh generation from a point cloud (spec section 7): KV-cached decoding one position per
// step, TreeDecoder stack rules, temperature by stack depth, top-k, EOS rule and n_eos
// schedule, the duplicate-face rule (O(1) hash set), re-sampling at rising temperature.
#include <atomic>
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include <torch/types.h>

#include "treemesh/mesh/mesh.hpp"
#include "treemesh/model/sampler.hpp"
#include "treemesh/nn/treemeshgpt.hpp"
#include "treemesh/token/completion.hpp"

namespace treemesh {

// Several samples at once: faces, stack and components are those of the first sample still
// running, steps the positions decoded so far, tokens/s over every running sample.
struct GenerateProgress {
  int64_t steps = 0, faces = 0, stack_depth = 0, components = 0;
  double seconds = 0, tokens_per_second = 0;
  int64_t running = 1;  // samples still decoding
};

// One decoder step as `generate --trace` writes it.
struct TraceStep {
  int64_t sample = 0, step = 0, slot = 0;  // slot: the KV-cache position the step wrote
  int kind = 0;                            // input: 0 SOS, 1 SOS2, 2 edge (u, v)
  int32_t u = -1, v = -1;                  // the input's vertex ids (-1: none)
  double temperature = 0, eos_bias = 0;    // of the first draw
  std::vector<std::pair<int32_t, float>> z_top;  // the top_k largest raw z logits (class, logit)
  float stop_logit = 0, eos_logit = 0;     // raw z logits of STOP (class Q) and EOS (Q + 1)
  int32_t z = -1, y = -1, x = -1;          // the accepted draw (z: Q STOP, Q + 1 EOS)
  int32_t target = 0;                      // the accepted target: vertex id, kStop or kEos
  int resamples = 0;                       // extra draws after a duplicate face
  bool rerun = false;                      // the reference's re-run decoded this step twice
};

struct GenerateOptions {
  uint64_t seed = 0;        // sample k draws with seed + k
  int64_t samples = 1;      // sequences decoded together for the one point cloud (generate_meshes)
  SamplingParams sampling;  // top-k, temperature schedule, EOS bias, greedy, re-sampling
  int64_t max_steps = 0;    // decoder positions per sample; 0 = config.max_seq_len
  int64_t max_faces = 0;    // a sample stops once it has this many faces; 0 = no limit
  // A duplicate face with an empty stack: false re-draws from the same hidden state (the
  // cache holds the step once); true does what the reference does: decodes the same input
  // again on the cache that holds it already and re-draws from that hidden state, and the
  // cache keeps both entries (docs/model.md).
  bool reference_resampling = false;
  // Completion (token/completion.hpp): these positions are forced for every sample, through the
  // decoder in one batched pass after the point prefix (cached once for all samples), and
  // each sample's tree state, vertices, faces and per-component EOS bias are the ones they
  // leave; generation goes on from there. max_steps and max_faces count the forced steps and
  // faces too. Must outlive the call.
  const ForcedPrefix* prefix = nullptr;
  std::function<void(const GenerateProgress&)> progress;  // called about twice a second
  std::function<void(const TraceStep&)> trace;            // called after every step
  const std::atomic<bool>* interrupt = nullptr;           // set -> stop, keep what exists
};

struct GenerateResult {
  QuantMesh mesh;                 // vertices as predicted (unique grid positions), raw faces
  std::vector<int32_t> targets;   // every accepted target (vertex id, kStop, kEos)
  int64_t steps = 0;
  int64_t forced_steps = 0, forced_faces = 0;  // of a completion: the prefix's (in steps, mesh.F)
  bool eos = false, interrupted = false;
  std::string stop_reason;        // "eos", "max-steps", "max-faces", "interrupted", ...
  double seconds = 0;
};

// points [N, 3] float in [-0.5, 0.5] (already normalized). The model is used as is
// (its dtype and device). opt.samples must be 1. [O(steps * (weights + steps * width))]
GenerateResult generate_mesh(TreeMeshGPTImpl& model, const torch::Tensor& points, const GenerateOptions& opt);
// opt.samples sequences for one point cloud in one batched decode: one prefix (encoded and
// cached once), and each step multiplies every weight by the running samples' rows at once,
// so the weights are read once per step for all. Sample k (seed opt.seed + k) is bit for bit
// the result generate_mesh gives for that seed alone; a sample that stops leaves the batch.
// -> one result per sample. [O(steps * (weights + samples * steps * width))]
std::vector<GenerateResult> generate_meshes(TreeMeshGPTImpl& model, const torch::Tensor& points,
                                            const GenerateOptions& opt);

// Output assembly: dequantize, merge equal positions, drop degenerate faces and faces
// with the same corner set as an earlier one, drop unreferenced vertices. [O(V + F)]
Mesh assemble_output(const QuantMesh& m);

}  // namespace treemesh
