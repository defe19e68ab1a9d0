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
#include "treemesh/model/treemeshgpt.hpp"

namespace treemesh {

struct GenerateProgress {
  int64_t steps = 0, faces = 0, stack_depth = 0, components = 0;
  double seconds = 0, tokens_per_second = 0;
};

struct GenerateOptions {
  uint64_t seed = 0;
  SamplingParams sampling;  // top-k, temperature schedule, EOS bias, greedy, re-sampling
  int64_t max_steps = 0;    // decoder positions; 0 = config.max_seq_len
  int64_t max_faces = 0;    // stop once this many faces exist; 0 = no limit
  std::function<void(const GenerateProgress&)> progress;  // called about twice a second
  const std::atomic<bool>* interrupt = nullptr;           // set -> stop, keep what exists
};

struct GenerateResult {
  QuantMesh mesh;                 // vertices as predicted (unique grid positions), raw faces
  std::vector<int32_t> targets;   // every accepted target (vertex id, kStop, kEos)
  int64_t steps = 0;
  bool eos = false, interrupted = false;
  std::string stop_reason;        // "eos", "max-steps", "max-faces", "interrupted", ...
  double seconds = 0;
};

// points [N, 3] float in [-0.5, 0.5] (already normalized). The model is used as is
// (its dtype and device). [O(steps * (weights + steps * width))]
GenerateResult generate_mesh(TreeMeshGPTImpl& model, const torch::Tensor& points, const GenerateOptions& opt);

// Output assembly: dequantize, merge equal positions, drop degenerate faces and faces
// with the same corner set as an earlier one, drop unreferenced vertices. [O(V + F)]
Mesh assemble_output(const QuantMesh& m);

}  // namespace treemesh
