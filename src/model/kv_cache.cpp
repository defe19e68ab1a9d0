// KV cache storage: allocation and byte counts (the decoder writes and reads the slots).
#include "treemesh/model/kv_cache.hpp"

#include <torch/torch.h>

namespace treemesh {

void KVCache::allocate(int64_t layers, int64_t heads, int64_t head_dim, int64_t capacity_slots,
                       torch::TensorOptions options) {
  k.clear();
  v.clear();
  // bf16 stays bf16 (the keys and values of a bf16 model are bf16 already, so this loses
  // nothing and halves the bytes each step reads); anything else is held in fp32
  if (c10::typeMetaToScalarType(options.dtype()) != torch::kBFloat16) options = options.dtype(torch::kFloat);
  for (int64_t l = 0; l < layers; ++l) {
    k.push_back(torch::empty({1, heads, capacity_slots, head_dim}, options));
    v.push_back(torch::empty({1, heads, capacity_slots, head_dim}, options));
  }
  capacity = capacity_slots;
  prefix_len = 0;
  length = 0;
}

int64_t KVCache::bytes() const {
  int64_t b = 0;
  for (auto& t : k) b += t.numel() * int64_t(t.element_size());
  for (auto& t : v) b += t.numel() * int64_t(t.element_size());
  return b;
}

int64_t KVCache::bytes_read_at(int64_t slot) const {
  if (k.empty()) return 0;
  return 2 * int64_t(k.size()) * k[0].size(1) * (slot + 1) * k[0].size(3) * int64_t(k[0].element_size());
}

}  // namespace treemesh
