#pragma once
// Element types of stored tensors (PyTorch storages, .tmw and safetensors files: the one
// vocabulary every reader and writer uses) and the conversions between the floating types.
// Host byte order is little-endian, as in every one of those formats.
#include <cstddef>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

namespace treemesh {

enum class DType { Float32, Float16, BFloat16, Float64, Int64, Int32, Int16, Int8, UInt8, Bool };

int dtype_size(DType t);          // bytes per element [O(1)]
const char* dtype_name(DType t);  // "float32", "float16", "bfloat16", ... (PyTorch's names) [O(1)]
// Parses a dtype_name() or the short forms "fp32", "fp16", "bf16", "fp64"; throws Error. [O(1)]
DType dtype_from_name(const std::string& name);
bool dtype_is_floating(DType t);  // float32/16/bf16/64 [O(1)]

// The safetensors format's names for them: "F32", "F16", "BF16", "F64", "I64", "I32", "I16",
// "I8", "U8", "BOOL". [O(1)]
const char* safetensors_dtype_name(DType t);
// The DType of a safetensors dtype name, or nullopt for one treemesh does not hold (U16,
// U32, U64, the F8 types, ...). [O(1)]
std::optional<DType> dtype_from_safetensors(const std::string& name);

// Number of elements of a shape; throws Error on a negative extent or int64 overflow. [O(ndim)]
int64_t shape_numel(const std::vector<int64_t>& shape);
std::string shape_string(const std::vector<int64_t>& shape);  // "[4, 6]" [O(ndim)]

// Converts n elements between floating dtypes (float32/float16/bfloat16/float64; identical
// dtypes copy; any other pair throws Error). Float-to-narrower rounds to nearest even; NaN
// stays NaN. src and dst must not overlap. [O(n)]
void convert_floats(DType from, const void* src, DType to, void* dst, size_t n);

uint16_t float_to_half(float f);       // IEEE binary16, round to nearest even [O(1)]
float half_to_float(uint16_t h);       // [O(1)]
uint16_t float_to_bfloat16(float f);   // round to nearest even [O(1)]
float bfloat16_to_float(uint16_t b);   // [O(1)]

}  // namespace treemesh
