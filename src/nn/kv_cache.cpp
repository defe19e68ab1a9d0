// KV cache storage: allocation and byte counts (the decoder writes and reads the slots).
#include "treemesh/nn/kv_cache.hpp"

#include <torch/torch.h>

#include "treemesh/error.hpp"

namespace treemesh {

void KVCache::allocate(int64_t layers, int64_t heads, int64_t head_dim, int64_t capacity_slots,
                       torch::TensorOptions options, int64_t sequences, int64_t shared_prefix_slots) {
  if (sequences < 1 || (sequences > 1 && (shared_prefix_slots < 0 || shared_prefix_slots > capacity_slots)))
    fail("KV cache: {} sequences sharing {} of {} slots", sequences, shared_prefix_slots, capacity_slots);
  if (sequences == 1) shared_prefix_slots = 0;
  const int64_t rows = shared_prefix_slots + sequences * (capacity_slots - shared_prefix_slots);
  k.clear();
  v.clear();
  // bf16 stays bf16 (the keys and values of a bf16 model are bf16 already, so this loses
  // nothing and halves the bytes each step reads); anything else is held in fp32
  if (c10::typeMetaToScalarType(options.dtype()) != torch::kBFloat16) options = options.dtype(torch::kFloat);
  for (int64_t l = 0; l < layers; ++l) {
    k.push_back(torch::empty({1, heads, rows, head_dim}, options));
    v.push_back(torch::empty({1, heads, rows, head_dim}, options));
  }
  capacity = capacity_slots;
  batch = sequences;
  shared_prefix = shared_prefix_slots;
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
