#pragma once
// Shared helpers of the model tests: the Python-made fixture and small random inputs.
#include <fstream>
#include <sstream>
#include <string>

#include <nlohmann/json.hpp>

#include "treemesh/nn/training_forward.hpp"
#include "core/test_util.hpp"

namespace treemesh::test {

// Switches a model's decode GEMV kernels for a scope and restores the previous setting
// however the scope ends (a failed ASSERT returns early).
class FastGemvScope {
 public:
  FastGemvScope(DecodeState& s, bool on) : state_(s), previous_(s.options.fast_gemv) { s.options.fast_gemv = on; }
  ~FastGemvScope() { state_.options.fast_gemv = previous_; }
  FastGemvScope(const FastGemvScope&) = delete;
  FastGemvScope& operator=(const FastGemvScope&) = delete;

 private:
  DecodeState& state_;
  bool previous_;
};

// Every parameter and buffer of `from` into `to` (same config, same dtype), so that two models
// start equal. [O(weights)]
inline void copy_weights(TreeMeshGPTImpl& from, TreeMeshGPTImpl& to) {
  torch::NoGradGuard ng;
  auto params = from.named_parameters(true), buffers = from.named_buffers(true);
  for (auto& [k, v] : model_state(to)) v.copy_(params.contains(k) ? params[k] : buffers[k]);
}

inline std::string model_fixture(const std::string& name) { return treemesh::test::fixtures_dir() + "/model/" + name; }

inline nlohmann::json read_json(const std::string& path) {
  std::ifstream f(path);
  std::stringstream ss;
  ss << f.rdbuf();
  return nlohmann::json::parse(ss.str());
}

// The fixture's example: points, vertices, training sequence.
inline TrainingExample fixture_example(const nlohmann::json& j) {
  TrainingExample ex;
  for (auto& p : j["points"]) ex.points.push_back({p[0].get<float>(), p[1].get<float>(), p[2].get<float>()});
  for (auto& v : j["vertices_q"]) ex.vertices.push_back({v[0].get<int32_t>(), v[1].get<int32_t>(), v[2].get<int32_t>()});
  for (auto& in : j["inputs"]) ex.sequence.inputs.push_back({in[0].get<int32_t>(), in[1].get<int32_t>()});
  for (auto& t : j["targets"]) ex.sequence.targets.push_back(t.get<int32_t>());
  return ex;
}

// A second example from the fixture's: its first 200 positions ending in EOS, and its
// cloud squashed along x (a batch of two examples of different lengths and clouds).
inline TrainingExample shortened_example(const TrainingExample& a) {
  TrainingExample b = a;
  b.sequence.inputs.resize(200);
  b.sequence.targets.resize(200);
  b.sequence.targets.back() = kEos;
  for (auto& p : b.points) p[0] *= 0.5f;
  return b;
}

}  // namespace treemesh::test
