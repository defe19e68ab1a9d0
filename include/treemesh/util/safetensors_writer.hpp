#pragma once
// Writes the safetensors format (the Hugging Face hub's: an 8-byte little-endian header
// length, a JSON header naming each tensor's dtype, shape and byte range, then the raw
// little-endian tensor bytes, 8-byte aligned header), so that numpy, PyTorch and the
// `safetensors` package read treemesh's arrays without treemesh.
#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include "treemesh/util/dtype.hpp"

namespace treemesh {

struct SafetensorsEntry {
  std::string name;
  DType dtype;
  std::vector<int64_t> shape;
  std::string bytes;            // row-major, little-endian; size = product(shape) * dtype size
};

// The 8-byte length and the JSON header (padded with spaces to a multiple of 8 bytes, so
// that the data starts 8-aligned) for tensors NAME/DTYPE/SHAPE stored back to back in this
// order. Throws Error for a negative dimension or a repeated name.
// [O(tensors)]
struct SafetensorsHeaderEntry {
  std::string name;
  DType dtype;
  std::vector<int64_t> shape;
};
std::string encode_safetensors_header(const std::vector<SafetensorsHeaderEntry>& entries,
                                      const std::map<std::string, std::string>& metadata = {});

// The file's bytes: entries in the given order, `metadata` as the header's "__metadata__"
// (string to string). Throws Error for a byte count that does not match the shape and
// dtype, or a repeated name. [O(total bytes)]
std::string encode_safetensors(const std::vector<SafetensorsEntry>& entries,
                               const std::map<std::string, std::string>& metadata = {});

}  // namespace treemesh
