// Sampler chain: logit transforms and choosers.
#include "treemesh/model/sampler.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>

#include "treemesh/error.hpp"

namespace treemesh {

namespace {
constexpr float kNegInf = -std::numeric_limits<float>::infinity();

int argmax(const std::vector<float>& v) {
  int best = -1;
  for (int i = 0; i < int(v.size()); ++i)
    if (!std::isnan(v[i]) && (best < 0 || v[i] > v[best])) best = i;
  return best;
}

// Draws from softmax(logits) over the finite entries. [O(n)]
int draw(const std::vector<float>& logits, Rng& rng) {
  const int best = argmax(logits);
  if (best < 0 || !std::isfinite(logits[best])) fail("sampler: no class left to draw");
  std::vector<double> w(logits.size(), 0.0);
  double total = 0;
  for (size_t i = 0; i < logits.size(); ++i)
    if (std::isfinite(logits[i])) total += (w[i] = std::exp(double(logits[i]) - double(logits[best])));
  double r = rng.uniform() * total;
  for (size_t i = 0; i < w.size(); ++i) {
    if (w[i] == 0.0) continue;
    if (r < w[i]) return int(i);
    r -= w[i];
  }
  return best;  // rounding at the very end of the range
}
}  // namespace

LogitTransform add_bias(int index, double bias) {
  return [=](std::vector<float>& l) {
    if (index >= 0 && index < int(l.size())) l[index] = float(double(l[index]) + bias);
  };
}

LogitTransform divide_by_temperature(double t) {
  if (!(t > 0)) fail("sampler: temperature must be > 0, got {}", t);
  return [=](std::vector<float>& l) {
    for (auto& x : l) x = float(double(x) / t);
  };
}

LogitTransform set_value(const std::vector<int>& indices, float value) {
  return [=](std::vector<float>& l) {
    for (int i : indices)
      if (i >= 0 && i < int(l.size())) l[i] = value;
  };
}

LogitTransform keep_top_k(int k) {
  return [=](std::vector<float>& l) {
    if (k <= 0 || k >= int(l.size())) return;
    std::vector<int> order(l.size());
    std::iota(order.begin(), order.end(), 0);
    std::partial_sort(order.begin(), order.begin() + k, order.end(), [&](int a, int b) {
      return l[a] > l[b] || (l[a] == l[b] && a < b);
    });
    std::vector<float> kept(l.size(), kNegInf);
    for (int i = 0; i < k; ++i) kept[order[i]] = l[order[i]];
    l.swap(kept);
  };
}

Chooser choose_greedy() {
  return [](const std::vector<float>& l, Rng&) {
    int best = argmax(l);
    if (best < 0) fail("sampler: empty logits");
    return best;
  };
}

Chooser choose_multinomial() { return [](const std::vector<float>& l, Rng& rng) { return draw(l, rng); }; }

Chooser choose_eos_rule(int eos) {
  return [=](const std::vector<float>& l, Rng& rng) {
    if (argmax(l) == eos) return eos;
    auto rest = l;
    if (eos >= 0 && eos < int(rest.size())) rest[eos] = kNegInf;
    return draw(rest, rng);
  };
}

int SamplerChain::sample(std::vector<float> logits, Rng& rng) const {
  for (auto& t : transforms) t(logits);
  return chooser(logits, rng);
}

}  // namespace treemesh
