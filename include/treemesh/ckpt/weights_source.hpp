#pragma once
// One loading API over the three weights formats: a PyTorch checkpoint (.pt, read by
// TorchCheckpoint, state dict under 'model'), a treemesh weights file (.tmw) or a
// safetensors file (the Hugging Face hub's, safetensors_file.hpp), chosen by the file's
// first bytes, never by its name. Tensors are read one at a time straight into caller memory (optionally
// converted between float32 / bfloat16 / float16), so loading never holds two copies.
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "treemesh/util/dtype.hpp"
#include "treemesh/ckpt/state_dict_layout.hpp"

namespace treemesh {

class TorchCheckpoint;
class WeightsFile;
class SafetensorsFile;

enum class WeightsFormat { Torch, Tmw, Safetensors };

struct SourceTensor {
  std::string name;
  DType dtype = DType::Float32;  // as stored
  std::vector<int64_t> shape;
  int64_t numel() const { return shape_numel(shape); }
  size_t bytes() const { return static_cast<size_t>(numel()) * static_cast<size_t>(dtype_size(dtype)); }
};

class WeightsSource {
 public:
  // Opens PATH as .tmw (magic "TMW1"), a PyTorch zip checkpoint ("PK") or safetensors (a
  // little-endian u64 header length, then '{'); throws Error otherwise. [O(table / pickle /
  // header)]
  static WeightsSource open(const std::string& path);

  WeightsFormat format() const;
  const char* format_name() const;  // "pytorch-zip", "treemesh-tmw" or "safetensors"
  const std::string& path() const;
  const std::vector<SourceTensor>& tensors() const;  // in file order
  const SourceTensor* find(const std::string& name) const;  // nullptr if absent [O(1)]
  std::vector<NamedShape> named_shapes() const;  // for check_state_dict / inference [O(keys)]

  // .tmw: the stored JSON config; safetensors: the JSON object in
  // __metadata__["treemesh_config"] (what convert-weights stores), else {}; .pt: {} (a .pt
  // carries no config).
  const nlohmann::json& config() const;
  // The model config: a .tmw's or safetensors' config["model_config"] when present (exact,
  // heads included);
  // otherwise inferred from the shapes (infer_model_config), with a legacy .tmw's
  // config["state_dict_config"]["heads"] as the heads hint. Throws Error "PATH: ...". [O(keys)]
  ModelConfig model_config() const;
  // Reads the stored PointEmbed basis (if any) and checks it against the fixed one
  // (check_point_embed_basis); a file without it is left to the layout check. [O(1)]
  void check_point_embed_basis() const;

  // Int8 weights files (ckpt/int8_weights.hpp): a quantized weight is listed once, as int8,
  // and its NAME_scale is not in tensors(); int8_scale(t) is that scale (float32 [out]), or
  // nullptr for any other tensor. read_as(t, a float dtype) dequantizes. [O(1)]
  const SourceTensor* int8_scale(const SourceTensor& t) const;
  bool has_int8_weights() const;

  // Copies tensor t in its stored dtype into dst (bytes == t.bytes()). [O(bytes)]
  void read(const SourceTensor& t, void* dst, size_t bytes) const;
  // Copies tensor t converted to `to` into dst (bytes == numel * dtype_size(to)); only
  // floating dtypes convert, and int8 weights with their scale (dequantized). Uses one temporary of the tensor's size when converting. [O(bytes)]
  void read_as(const SourceTensor& t, DType to, void* dst, size_t bytes) const;

  // Checksum checks on reads (zip CRC-32 / .tmw per-tensor CRC-32; safetensors has none);
  // default on.
  void set_verify_checksums(bool on);

  const TorchCheckpoint* torch_checkpoint() const;  // nullptr unless format() == Torch
  const WeightsFile* weights_file() const;          // nullptr unless format() == Tmw
  const SafetensorsFile* safetensors_file() const;  // nullptr unless format() == Safetensors

  WeightsSource(WeightsSource&&) noexcept;
  WeightsSource& operator=(WeightsSource&&) noexcept;
  ~WeightsSource();

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
  WeightsSource();
};

// The check of `inspect-model --strict` and of the model store (ckpt/model_store.hpp): the
// file's model config (stored, else inferred from its shapes), its state dict compared key by
// key with expected_state_dict(config), and the fixed PointEmbed basis. A config that cannot
// be inferred or a wrong basis is a failed check, not an exception. [O(keys)]
struct ReferenceLayoutCheck {
  bool ok = false;
  std::string verdict;         // "matches the reference layout (71 keys)", else what does not
  bool has_config = false;     // `config` holds the file's model sizes
  bool config_stored = false;  // taken from the file's own config, not inferred from shapes
  ModelConfig config;
};
ReferenceLayoutCheck check_reference_layout(const WeightsSource& src);

// Reads every tensor once, in stored dtype, with the file's checksums on (zip and .tmw
// CRC-32): a spliced or truncated download whose table of contents survived fails here.
// Throws Error naming the file and tensor. [O(size), one tensor in memory at a time]
void read_every_tensor(const WeightsSource& src);

}  // namespace treemesh
