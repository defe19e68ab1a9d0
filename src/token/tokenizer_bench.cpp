#include "treemesh/token/tokenizer_bench.hpp"

#include <algorithm>
#include <chrono>

#include "treemesh/error.hpp"
#include "treemesh/mesh/quantize.hpp"
#include "treemesh/token/tree_sequence.hpp"

namespace treemesh {
namespace {

template <typename F>
double median_seconds(int repeats, F&& f) {
  std::vector<double> t;
  for (int i = 0; i < std::max(1, repeats); ++i) {
    auto t0 = std::chrono::steady_clock::now();
    f();
    t.push_back(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
  }
  std::sort(t.begin(), t.end());
  return t[t.size() / 2];
}

}  // namespace

TokenizerTiming time_tokenizer(const std::string& name, const Mesh& m, int bits, int repeats) {
  TokenizerTiming r;
  r.name = name;
  QuantMesh q;
  r.prepare_s = median_seconds(repeats, [&] {
    Mesh n = m;
    normalize(n, NormalizeMode::Training);
    q = quantize_and_clean(n, bits);
  });
  r.faces = static_cast<int64_t>(q.F.size());
  DecoderSequence s;
  r.encode_s = median_seconds(repeats, [&] { s = to_decoder_sequence(encode_traversal(q)); });
  int64_t decoded = 0;
  r.decode_s = median_seconds(repeats, [&] {
    decoded = static_cast<int64_t>(decode_sequence(s, static_cast<int32_t>(q.V.size())).faces.size());
  });
  if (decoded != r.faces) fail("{}: decoding gave {} faces, expected {}", name, decoded, r.faces);
  return r;
}

}  // namespace treemesh
