#pragma once
// Reading PyTorch checkpoints (torch.save zip archives) without Python and without
// LibTorch: a zip reader plus a restricted pickle interpreter that accepts only what a
// state dict needs and refuses every other global. Safe on untrusted input: every read is
// bounds-checked and every failure is an Error with one line saying what and where.
//
// Contract used by the model code (src/model): open the file, look at tensors(), and copy
// each storage straight into the destination tensor's memory with read_storage, so that
// a 1.6 GB checkpoint is never held twice.
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "treemesh/util/dtype.hpp"  // DType, dtype_size, dtype_name

namespace treemesh {

class ZipReader;

// One tensor of the state dict: a view into a storage (torch._utils._rebuild_tensor_v2).
struct TensorRecord {
  std::string name;                // state-dict key, e.g. "decoder.layers.0.1.to_q.weight"
  DType dtype = DType::Float32;
  std::vector<int64_t> shape;
  std::vector<int64_t> stride;     // in elements
  int64_t storage_offset = 0;      // in elements
  std::string storage_key;         // archive entry "<prefix>/data/<key>" (read_storage's key)
  int64_t storage_numel = 0;       // elements in the whole storage (from the archive entry)
  int64_t numel() const;
  bool contiguous() const;
};

class TorchCheckpoint {
 public:
  // Opens PATH, parses data.pkl. `dict_key` selects the state dict inside the top-level
  // dict ("model" for the reference checkpoints); empty = the top-level object itself must
  // be the state dict. Throws Error.
  static TorchCheckpoint open(const std::string& path, const std::string& dict_key = "model");
  // The same for an archive held in memory (tests, fuzzing); `name` appears in messages.
  static TorchCheckpoint open_bytes(std::string bytes, const std::string& name,
                                    const std::string& dict_key = "model");

  const std::vector<TensorRecord>& tensors() const;  // in state-dict order
  const TensorRecord* find(const std::string& name) const;  // nullptr if absent [O(1)]
  const std::vector<std::string>& top_level_keys() const;  // keys of the top-level dict
  // One line per top-level entry: "step: int 1234", "model: dict (291 entries)". [O(keys)]
  std::vector<std::string> top_level_summary() const;
  const std::string& path() const;
  // Whether read_storage / whole-storage read_tensor check the archive's CRC-32 (default on;
  // off saves about half of the load time with zlib's CRC).
  void set_verify_crc(bool on);
  uint64_t storage_bytes() const;  // sum over the distinct storages of the state dict
  // Copies storage `key` (all storage_numel elements) into dst, which holds `bytes` bytes.
  void read_storage(const std::string& key, void* dst, size_t bytes) const;
  // CRC-32 of the archive entry is checked. [O(storage bytes)]
  // Copies tensor `t` (any strides) into dst as a contiguous array of t.numel() elements;
  // bytes must be t.numel() * dtype_size(t.dtype). A tensor covering its whole storage is
  // read with read_storage (CRC checked); a contiguous part of a storage with one pread; a
  // strided view through a temporary copy of the storage span it touches. [O(span)]
  void read_tensor(const TensorRecord& t, void* dst, size_t bytes) const;

  TorchCheckpoint(TorchCheckpoint&&) noexcept;
  TorchCheckpoint& operator=(TorchCheckpoint&&) noexcept;
  ~TorchCheckpoint();

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
  TorchCheckpoint();
  static TorchCheckpoint from_zip(ZipReader zip, const std::string& dict_key);
};

}  // namespace treemesh
