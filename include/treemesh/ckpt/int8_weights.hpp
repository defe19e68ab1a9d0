#pragma once
// Int8 weights for CPU decoding (per output row, as llama.cpp's Q8_0 per block): W[r][i] ~
// scale[r] * Wq[r][i] with Wq in -127..127. The one definition of which tensors are quantized,
// how a scale is named in a file, and the quantize / dequantize arithmetic that
// `convert-weights --dtype int8`, the loaders and `generate --dtype int8` share. Torch-free.
//
// In a file (.tmw or safetensors) a quantized weight NAME is stored as int8 [out, in] beside
// NAME_scale, float32 [out]; every other tensor is a float as in any weights file.
#include <cstdint>
#include <string>
#include <vector>

#include "treemesh/util/dtype.hpp"

namespace treemesh {

// The scale tensor's name for quantized weight `name`: name + "_scale". [O(|name|)]
std::string int8_scale_name(const std::string& name);

// True for the weights decoding reads every step: the 2-D ".weight" of a linear in the
// decoder, the input embedding (fc_edges, fc_edges_2) and the z/y/x heads. The point
// encoder, the coordinate embeddings and every norm stay float. [O(|name|)]
bool int8_quantizable(const std::string& name, const std::vector<int64_t>& shape);

// Symmetric per-row quantization of bf16 W [out, in] (bf16 bit patterns): scale[r] =
// max |W[r]| / 127 (1 for an all-zero row), Wq[r][i] = round(W[r][i] / scale[r]) (nearest
// even), clamped to -127..127. Wq [out, in], scale [out]. [O(out * in)]
void quantize_rows_int8(const uint16_t* W, int64_t out, int64_t in, int8_t* Wq, float* scale);

// The weights a quantized file stands for: dst[r][i] = float(Wq[r][i]) * scale[r] in fp32,
// then rounded to `to` (nearest even for bf16 / fp16): exactly what `generate --dtype int8`
// puts in the bf16 weights it quantizes. `to` is a floating dtype; dst holds out * in of it.
// [O(out * in)]
void dequantize_rows_int8(const int8_t* Wq, const float* scale, int64_t out, int64_t in, DType to, void* dst);

}  // namespace treemesh
