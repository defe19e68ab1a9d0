#pragma once
// KV cache of the decoder: per attention layer one preallocated K and V tensor of
// [1, H, rows, h]. Slot s holds the keys/values of decoder position s (prefix first,
// then one slot per generated step). A step writes its own slot, so re-running a step
// overwrites it and nothing stale survives; nothing is ever concatenated.
// A batch of sequences decoded together (several seeds for one point cloud) shares the
// prefix, stored once: rows [0, prefix) are the prefix, then each sequence's own steps
// (capacity - prefix rows each). One sequence: row = slot.
#include <vector>

#include <torch/types.h>

namespace treemesh {

struct KVCache {
  std::vector<torch::Tensor> k, v;  // per attention layer: [1, H, capacity, h]
  int64_t capacity = 0;             // slots allocated (prefix + maximum steps)
  int64_t prefix_len = 0;           // slots [0, prefix_len) hold the point-cloud prefix
  int64_t length = 0;               // slots [0, length) are valid
  int64_t batch = 1;                // sequences sharing the prefix
  int64_t shared_prefix = 0;        // batch > 1: slots [0, shared_prefix) are stored once

  // Allocates `layers` K/V tensors of capacity slots (uninitialised) in bf16 when options
  // ask for bf16 (a bf16 model's keys and values are bf16 already: half the bytes, the same
  // numbers), otherwise fp32. Attention arithmetic is fp32 either way. Options give the
  // device. [O(capacity)]
  // batch > 1 sequences of capacity_slots each share their first `shared_prefix_slots`
  // slots (the prefill, and a completion's forced steps after it, write them once, as sequence 0's).
  // [O(capacity * batch)]
  void allocate(int64_t layers, int64_t heads, int64_t head_dim, int64_t capacity_slots,
                torch::TensorOptions options, int64_t sequences = 1, int64_t shared_prefix_slots = 0);
  // Rows between two sequences' step slots. [O(1)]
  int64_t tail_stride() const { return capacity - shared_prefix; }
  // The tensor row of sequence b's slot s. [O(1)]
  int64_t row(int64_t b, int64_t s) const { return s < shared_prefix ? s : s + b * tail_stride(); }
  // Bytes held by all K and V tensors.
  int64_t bytes() const;
  // Bytes a step of one sequence at slot `slot` reads from the cache (K and V of slots [0, slot]).
  int64_t bytes_read_at(int64_t slot) const;
};

}  // namespace treemesh
