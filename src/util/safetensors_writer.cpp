// safetensors encoding (see safetensors_writer.hpp).
#include "treemesh/util/safetensors_writer.hpp"

#include <cstring>
#include <set>

#include <nlohmann/json.hpp>

#include "treemesh/error.hpp"

namespace treemesh {


std::string encode_safetensors_header(const std::vector<SafetensorsHeaderEntry>& entries,
                                      const std::map<std::string, std::string>& metadata) {
  nlohmann::ordered_json header = nlohmann::ordered_json::object();
  if (!metadata.empty()) header["__metadata__"] = metadata;
  std::set<std::string> names;
  uint64_t offset = 0;
  for (const auto& e : entries) {
    if (e.name == "__metadata__") fail("safetensors: '__metadata__' cannot name a tensor");
    if (!names.insert(e.name).second) fail("safetensors: tensor '{}' given twice", e.name);
    uint64_t n = 1;
    for (int64_t d : e.shape) {
      if (d < 0) fail("safetensors: tensor '{}' has a negative dimension", e.name);
      n *= uint64_t(d);
    }
    const uint64_t bytes = n * uint64_t(dtype_size(e.dtype));
    header[e.name] = {{"dtype", safetensors_dtype_name(e.dtype)}, {"shape", e.shape}, {"data_offsets", {offset, offset + bytes}}};
    offset += bytes;
  }
  std::string text = header.dump();
  text.append((8 - text.size() % 8) % 8, ' ');  // the format pads the header with spaces
  std::string out(8, '\0');
  const uint64_t len = text.size();
  for (int i = 0; i < 8; ++i) out[size_t(i)] = char((len >> (8 * i)) & 0xff);
  return out + text;
}

std::string encode_safetensors(const std::vector<SafetensorsEntry>& entries,
                               const std::map<std::string, std::string>& metadata) {
  std::vector<SafetensorsHeaderEntry> specs;
  for (const auto& e : entries) {
    int64_t n = 1;
    for (int64_t d : e.shape) {
      if (d < 0) fail("safetensors: tensor '{}' has a negative dimension", e.name);
      n *= d;
    }
    if (int64_t(e.bytes.size()) != n * dtype_size(e.dtype))
      fail("safetensors: tensor '{}' has {} bytes, its shape and dtype need {}", e.name, e.bytes.size(),
           n * dtype_size(e.dtype));
    specs.push_back({e.name, e.dtype, e.shape});
  }
  std::string out = encode_safetensors_header(specs, metadata);
  for (const auto& e : entries) out += e.bytes;
  return out;
}

}  // namespace treemesh
