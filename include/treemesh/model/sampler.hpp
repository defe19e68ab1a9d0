#pragma once
// Composable sampling of one class from a logit vector: a chain of logit transforms
// (bias, temperature, forbid, top-k) followed by a chooser (greedy, multinomial, or the
// reference's EOS rule). Torch-free; deterministic for a given seed on every platform
// (own uniform draw from mt19937_64, no std::distribution).
#include <cstdint>
#include <functional>
#include <random>
#include <vector>

namespace treemesh {

class Rng {
 public:
  explicit Rng(uint64_t seed) : engine_(seed) {}
  double uniform() { return double(engine_() >> 11) * (1.0 / 9007199254740992.0); }  // [0, 1)
 private:
  std::mt19937_64 engine_;
};

// A transform edits logits in place; -inf marks a class that cannot be drawn.
using LogitTransform = std::function<void(std::vector<float>& logits)>;
// A chooser returns the drawn class index.
using Chooser = std::function<int(const std::vector<float>& logits, Rng& rng)>;

LogitTransform add_bias(int index, double bias);       // logits[index] += bias
LogitTransform divide_by_temperature(double t);        // logits /= t (t > 0)
LogitTransform set_value(const std::vector<int>& indices, float value);  // e.g. -999
LogitTransform keep_top_k(int k);                      // others -> -inf (ties: lower index)

Chooser choose_greedy();                               // argmax (lowest index on ties)
Chooser choose_multinomial();                          // softmax over finite logits
// The reference's EOS rule: if `eos` is the argmax it is chosen; otherwise it is removed
// and a class is drawn (multinomial) from the remaining finite logits.
Chooser choose_eos_rule(int eos);

struct SamplerChain {
  std::vector<LogitTransform> transforms;
  Chooser chooser = choose_multinomial();
  // Applies the transforms to a copy of `logits` and draws. [O(n log k)]
  int sample(std::vector<float> logits, Rng& rng) const;
};

}  // namespace treemesh
