// The int8 decode-weights rule and arithmetic (see int8_weights.hpp).
#include "treemesh/ckpt/int8_weights.hpp"

#include <algorithm>
#include <cmath>

#include "treemesh/error.hpp"

namespace treemesh {

std::string int8_scale_name(const std::string& name) { return name + "_scale"; }

bool int8_quantizable(const std::string& name, const std::vector<int64_t>& shape) {
  auto starts = [&](const char* p) { return name.rfind(p, 0) == 0; };
  auto ends = [&](const std::string& s) {
    return name.size() >= s.size() && name.compare(name.size() - s.size(), s.size(), s) == 0;
  };
  if (shape.size() != 2 || !ends(".weight")) return false;
  return starts("decoder.") || starts("fc_edges.") || starts("fc_edges_2.") || starts("head_coord1.") ||
         starts("head_coord2.") || starts("head_coord3.");
}

void quantize_rows_int8(const uint16_t* W, int64_t out, int64_t in, int8_t* Wq, float* scale) {
  for (int64_t r = 0; r < out; ++r) {
    const uint16_t* w = W + r * in;
    float amax = 0;
    for (int64_t i = 0; i < in; ++i) amax = std::max(amax, std::abs(bfloat16_to_float(w[i])));
    const float s = amax > 0 ? amax / 127.f : 1.f;
    scale[r] = s;
    for (int64_t i = 0; i < in; ++i)
      Wq[r * in + i] = int8_t(std::clamp(std::nearbyint(bfloat16_to_float(w[i]) / s), -127.f, 127.f));
  }
}

void dequantize_rows_int8(const int8_t* Wq, const float* scale, int64_t out, int64_t in, DType to, void* dst) {
  if (!dtype_is_floating(to)) fail("int8 weights: cannot dequantize to {}", dtype_name(to));
  if (to == DType::BFloat16) {  // the common case, without convert_floats' per-element dispatch
    auto* out16 = static_cast<uint16_t*>(dst);
    for (int64_t r = 0; r < out; ++r)
      for (int64_t i = 0; i < in; ++i) out16[r * in + i] = float_to_bfloat16(float(Wq[r * in + i]) * scale[r]);
    return;
  }
  std::vector<float> row(static_cast<size_t>(in));
  const size_t step = static_cast<size_t>(in) * static_cast<size_t>(dtype_size(to));
  for (int64_t r = 0; r < out; ++r) {
    for (int64_t i = 0; i < in; ++i) row[size_t(i)] = float(Wq[r * in + i]) * scale[r];
    convert_floats(DType::Float32, row.data(), to, static_cast<unsigned char*>(dst) + size_t(r) * step, size_t(in));
  }
}

}  // namespace treemesh
