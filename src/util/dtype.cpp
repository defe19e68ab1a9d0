// DType names and sizes, and the fp32 <-> fp16 / bf16 / fp64 conversions used when weights
// are converted or loaded into a model of another precision.
#include "treemesh/util/dtype.hpp"

#include <bit>
#include <cmath>
#include <cstring>
#include <limits>
#include <optional>
#include <string>

#include "treemesh/error.hpp"

namespace treemesh {

static_assert(std::endian::native == std::endian::little, "treemesh assumes a little-endian host");

int dtype_size(DType t) {
  switch (t) {
    case DType::Float32: return 4;
    case DType::Float16: return 2;
    case DType::BFloat16: return 2;
    case DType::Float64: return 8;
    case DType::Int64: return 8;
    case DType::Int32: return 4;
    case DType::Int16: return 2;
    case DType::Int8: return 1;
    case DType::UInt8: return 1;
    case DType::Bool: return 1;
  }
  return 1;
}

const char* dtype_name(DType t) {
  switch (t) {
    case DType::Float32: return "float32";
    case DType::Float16: return "float16";
    case DType::BFloat16: return "bfloat16";
    case DType::Float64: return "float64";
    case DType::Int64: return "int64";
    case DType::Int32: return "int32";
    case DType::Int16: return "int16";
    case DType::Int8: return "int8";
    case DType::UInt8: return "uint8";
    case DType::Bool: return "bool";
  }
  return "?";
}

DType dtype_from_name(const std::string& name) {
  static const DType all[] = {DType::Float32, DType::Float16, DType::BFloat16, DType::Float64,
                              DType::Int64,   DType::Int32,   DType::Int16,    DType::Int8,
                              DType::UInt8,   DType::Bool};
  for (DType t : all)
    if (name == dtype_name(t)) return t;
  if (name == "fp32") return DType::Float32;
  if (name == "fp16" || name == "half") return DType::Float16;
  if (name == "bf16") return DType::BFloat16;
  if (name == "fp64" || name == "double") return DType::Float64;
  fail("unknown dtype '{}' (expected fp32, bf16, fp16, fp64 or a PyTorch dtype name)", name);
}

bool dtype_is_floating(DType t) {
  return t == DType::Float32 || t == DType::Float16 || t == DType::BFloat16 ||
         t == DType::Float64;
}

int64_t shape_numel(const std::vector<int64_t>& shape) {
  int64_t n = 1;
  for (int64_t d : shape) {
    if (d < 0) fail("negative extent {} in shape {}", d, shape_string(shape));
    if (d != 0 && n > std::numeric_limits<int64_t>::max() / d)
      fail("shape {} has more than 2^63 elements", shape_string(shape));
    n *= d;
  }
  return n;
}

std::string shape_string(const std::vector<int64_t>& shape) {
  std::string s = "[";
  for (size_t i = 0; i < shape.size(); ++i) s += (i ? ", " : "") + std::to_string(shape[i]);
  return s + "]";
}

uint16_t float_to_half(float f) {
  uint32_t x = std::bit_cast<uint32_t>(f);
  uint32_t sign = (x >> 16) & 0x8000u;
  uint32_t absx = x & 0x7fffffffu;
  if (absx > 0x7f800000u) return static_cast<uint16_t>(sign | 0x7e00u);  // NaN
  if (absx >= 0x477ff000u) return static_cast<uint16_t>(sign | 0x7c00u);  // overflow -> inf
  if (absx < 0x38800000u) {  // result is subnormal or zero: scale into integer units of 2^-24
    float a = std::bit_cast<float>(absx);
    // nearbyint rounds half to even under the default rounding mode.
    uint32_t m = static_cast<uint32_t>(std::nearbyint(a * 16777216.0f));
    return static_cast<uint16_t>(sign | m);  // m == 0x400 rolls into the smallest normal
  }
  uint32_t mant = absx & 0x7fffffu;
  uint32_t exp = (absx >> 23) - 112;  // rebias 127 -> 15
  uint32_t h = (exp << 10) | (mant >> 13);
  uint32_t rest = mant & 0x1fffu;
  if (rest > 0x1000u || (rest == 0x1000u && (h & 1u))) ++h;  // carry may bump the exponent
  return static_cast<uint16_t>(sign | h);
}

float half_to_float(uint16_t h) {
  uint32_t sign = static_cast<uint32_t>(h & 0x8000u) << 16;
  uint32_t exp = (h >> 10) & 0x1fu;
  uint32_t mant = h & 0x3ffu;
  if (exp == 0) {
    float v = static_cast<float>(mant) * (1.0f / 16777216.0f);
    return sign ? -v : v;
  }
  if (exp == 31) return std::bit_cast<float>(sign | 0x7f800000u | (mant << 13));
  return std::bit_cast<float>(sign | ((exp + 112) << 23) | (mant << 13));
}

uint16_t float_to_bfloat16(float f) {
  uint32_t x = std::bit_cast<uint32_t>(f);
  if ((x & 0x7fffffffu) > 0x7f800000u) return static_cast<uint16_t>((x >> 16) | 0x40u);  // NaN
  uint32_t rounding = 0x7fffu + ((x >> 16) & 1u);
  return static_cast<uint16_t>((x + rounding) >> 16);
}

float bfloat16_to_float(uint16_t b) { return std::bit_cast<float>(static_cast<uint32_t>(b) << 16); }

namespace {
float load_float(DType t, const unsigned char* p) {
  switch (t) {
    case DType::Float32: { float v; std::memcpy(&v, p, 4); return v; }
    case DType::Float16: { uint16_t v; std::memcpy(&v, p, 2); return half_to_float(v); }
    case DType::BFloat16: { uint16_t v; std::memcpy(&v, p, 2); return bfloat16_to_float(v); }
    default: return 0.0f;
  }
}
void store_float(DType t, float v, unsigned char* p) {
  switch (t) {
    case DType::Float32: std::memcpy(p, &v, 4); break;
    case DType::Float16: { uint16_t h = float_to_half(v); std::memcpy(p, &h, 2); break; }
    case DType::BFloat16: { uint16_t h = float_to_bfloat16(v); std::memcpy(p, &h, 2); break; }
    default: break;
  }
}
}  // namespace

void convert_floats(DType from, const void* src, DType to, void* dst, size_t n) {
  if (!dtype_is_floating(from) || !dtype_is_floating(to))
    fail("cannot convert {} to {}: only floating dtypes convert", dtype_name(from), dtype_name(to));
  auto* s = static_cast<const unsigned char*>(src);
  auto* d = static_cast<unsigned char*>(dst);
  if (from == to) {
    std::memcpy(d, s, n * static_cast<size_t>(dtype_size(from)));
    return;
  }
  const size_t si = dtype_size(from), di = dtype_size(to);
  for (size_t i = 0; i < n; ++i) {
    if (from == DType::Float64) {
      double v;
      std::memcpy(&v, s + i * si, 8);
      store_float(to, static_cast<float>(v), d + i * di);  // fp64 -> fp32 first (two roundings)
    } else if (to == DType::Float64) {
      double v = load_float(from, s + i * si);
      std::memcpy(d + i * di, &v, 8);
    } else {
      store_float(to, load_float(from, s + i * si), d + i * di);
    }
  }
}

namespace {

// The safetensors format's names for the element types.
struct DTypeName {
  DType dtype;
  const char* name;
};
constexpr DTypeName kNames[] = {
    {DType::Float32, "F32"}, {DType::Float16, "F16"}, {DType::BFloat16, "BF16"}, {DType::Float64, "F64"},
    {DType::Int64, "I64"},   {DType::Int32, "I32"},   {DType::Int16, "I16"},     {DType::Int8, "I8"},
    {DType::UInt8, "U8"},    {DType::Bool, "BOOL"},
};

}  // namespace

const char* safetensors_dtype_name(DType t) {
  for (const auto& n : kNames)
    if (n.dtype == t) return n.name;
  fail("safetensors: no name for dtype {}", dtype_name(t));
}

std::optional<DType> dtype_from_safetensors(const std::string& name) {
  for (const auto& n : kNames)
    if (name == n.name) return n.dtype;
  return std::nullopt;
}

}  // namespace treemesh
