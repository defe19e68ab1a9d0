#pragma once
// A restricted pickle interpreter for PyTorch state dicts (the data.pkl of a torch.save
// archive, protocol 2). It builds a tree of plain values - None, bool, int, float, str,
// bytes, list, tuple, dict - plus tensors (torch._utils._rebuild_tensor_v2 /
// _rebuild_parameter over a persistent storage id) and refuses every other global with an
// Error "CONTEXT offset N: refused global MODULE.NAME". No Python object is ever created and
// no code is run: it is safe on hostile input. The interpreter is a flat loop over an
// explicit stack (no recursion), every length is checked against the remaining bytes, and
// the number of values is capped, so memory stays proportional to the pickle's size.
#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "treemesh/util/dtype.hpp"

namespace treemesh {

struct PickleStorage {
  std::string key;      // archive key: the storage lives in entry "<prefix>/data/<key>"
  DType dtype = DType::Float32;
  int64_t numel = 0;    // as pickled (elements)
};

struct PickleTensor {
  uint32_t storage = 0;  // index into PickleTree::storages
  int64_t storage_offset = 0;
  std::vector<int64_t> shape, stride;
};

// Values live in one arena and refer to each other by index, so shared and even cyclic
// references (memo) are harmless and destruction is flat.
struct PickleValue {
  enum Kind : uint8_t { None, Bool, Int, BigInt, Float, String, Bytes, List, Tuple, Dict,
                        Tensor, Storage, Global, Mark };
  Kind kind = None;
  int64_t i = 0;                // Bool, Int; Tensor: index into tensors; Storage: storages
  double f = 0;                 // Float
  std::string s;                // String, Bytes, Global ("module.name")
  std::vector<uint32_t> items;  // List/Tuple: values; Dict: key, value, key, value, ...
};

struct PickleTree {
  std::vector<PickleValue> values;
  std::vector<PickleStorage> storages;
  std::vector<PickleTensor> tensors;
  uint32_t root = 0;
  const PickleValue& at(uint32_t v) const { return values.at(v); }
  // The value stored under string key `key` of dict `dict` (last one wins, like Python);
  // -1 if absent. [O(entries)]
  int64_t dict_get(uint32_t dict, std::string_view key) const;
  // A short description for messages: "dict (3 entries)", "int 7", "str 'x'". [O(1)]
  std::string describe(uint32_t v) const;
};

// What one pickle may make. A .pt's data.pkl may be deflated (up to about 1000:1), so a 15 KB
// file can carry a 15 MB pickle: callers set the limits in proportion to the file's own size
// (for_file_bytes), not to the decompressed pickle.
struct UnpickleLimits {
  size_t max_values = size_t{1} << 22;        // arena cap (each opcode creates at most one value)
  size_t max_memo = size_t{1} << 22;          // memo entries
  size_t max_string_bytes = size_t{1} << 28;  // bytes held by all strings and bytes values
  // Limits for a pickle read from a file of `file_bytes` bytes: 4 values, 4 memo entries and
  // 64 string bytes per file byte, at least 65,536 values / entries and 16 MiB, at most the
  // defaults. A real state dict needs about 12 values per tensor. [O(1)]
  static UnpickleLimits for_file_bytes(uint64_t file_bytes);
};

// Interprets `data`. `context` prefixes every error message (e.g. "ckpt.pt: data.pkl").
// Throws Error. [O(size of data)]
PickleTree unpickle_restricted(std::string_view data, const std::string& context,
                               const UnpickleLimits& limits = {});

}  // namespace treemesh
