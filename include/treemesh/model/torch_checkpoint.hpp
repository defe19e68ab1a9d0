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

namespace treemesh {

enum class DType { Float32, Float16, BFloat16, Float64, Int64, Int32, Int16, Int8, UInt8, Bool };
int dtype_size(DType t);
const char* dtype_name(DType t);

// One tensor of the state dict: a view into a storage (torch._utils._rebuild_tensor_v2).
struct TensorRecord {
  std::string name;                // state-dict key, e.g. "decoder.layers.0.1.to_q.weight"
  DType dtype = DType::Float32;
  std::vector<int64_t> shape;
  std::vector<int64_t> stride;     // in elements
  int64_t storage_offset = 0;      // in elements
  std::string storage_key;         // archive entry "<prefix>/data/<key>"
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

  const std::vector<TensorRecord>& tensors() const;
  const std::vector<std::string>& top_level_keys() const;  // keys of the top-level dict
  // Copies storage `key` (all storage_numel elements) into dst, which holds `bytes` bytes.
  void read_storage(const std::string& key, void* dst, size_t bytes) const;
  // Copies tensor `t` (any strides) into dst as a contiguous array of t.numel() elements.
  void read_tensor(const TensorRecord& t, void* dst, size_t bytes) const;

  TorchCheckpoint(TorchCheckpoint&&) noexcept;
  TorchCheckpoint& operator=(TorchCheckpoint&&) noexcept;
  ~TorchCheckpoint();

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
  TorchCheckpoint();
};

}  // namespace treemesh
