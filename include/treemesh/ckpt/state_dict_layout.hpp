#pragma once
// The reference TreeMeshGPT state-dict layout (spec section 4): every key with its shape for
// a given set of sizes - 291 keys for the published weights - and a validator that reports,
// in one message, exactly which keys are missing, unexpected or of the wrong shape. The
// LibTorch model checks its named_parameters() + buffers against this same list.
#include <cstdint>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

namespace treemesh {

// The sizes that determine the state-dict shapes. heads is not visible in the shapes; the
// reference uses heads of width 64 (heads = dim / 64).
struct StateDictConfig {
  int64_t dim = 1024;          // D: decoder width (sos_emb)
  int64_t depth = 24;          // attention + feed-forward pairs (decoder.layers has 2 * depth)
  int64_t heads = 16;          // decoder attention heads (16 x 64 in the reference)
  int64_t point_dim = 512;     // C: point-encoder width (pc_encoder.Q columns, sos_emb_2)
  int64_t num_latents = 2048;  // point-cloud latent queries (pc_encoder.Q rows)
  int64_t latent_dim = 64;     // pc_encoder.to_latent.1 output (pc_adapter input)
  int quant_bits = 7;          // q: coordinate classes Q = 2^q; head_coord1 outputs Q + 2
  bool operator==(const StateDictConfig&) const = default;
};
void to_json(nlohmann::json& j, const StateDictConfig& c);
void from_json(const nlohmann::json& j, StateDictConfig& c);  // missing keys keep defaults
// "D=1024 depth=24 heads=16 C=512 latents=2048x64 q=7" [O(1)]
std::string describe(const StateDictConfig& c);
// The published checkpoints' sizes (treemeshgpt_7bit.pt / _9bit.pt). [O(1)]
StateDictConfig reference_state_dict_config(int quant_bits);

struct NamedShape {
  std::string name;
  std::vector<int64_t> shape;
  bool buffer = false;  // a registered buffer (pc_encoder.point_embed.basis), not a parameter
};

// All state-dict keys with their shapes, in PyTorch's state_dict() order. Throws Error for
// a non-positive size. [O(depth)]
std::vector<NamedShape> expected_state_dict(const StateDictConfig& c);
int64_t parameter_count(const StateDictConfig& c);  // elements of all non-buffer entries [O(depth)]

struct WrongShape {
  std::string name;
  std::vector<int64_t> expected, actual;
};
struct LayoutCheck {
  std::vector<std::string> missing, unexpected;  // in expected / actual order
  std::vector<WrongShape> wrong_shape;
  bool ok() const { return missing.empty() && unexpected.empty() && wrong_shape.empty(); }
  // One line: "2 missing (a, b); 1 unexpected (c); 1 wrong shape (d: expected [2] got [3])",
  // or "ok (291 keys)". Every offending key is named. [O(keys)]
  std::string message() const;
};
// Compares actual entries (order ignored) with the expected ones. [O(keys)]
LayoutCheck check_state_dict(const std::vector<NamedShape>& actual, const std::vector<NamedShape>& expected);
// Throws Error "WHAT: state dict does not match CONFIG: <message>" unless it matches. [O(keys)]
void require_state_dict(const std::vector<NamedShape>& actual, const StateDictConfig& c, const std::string& what);

// Infers the sizes from the shapes of a reference-layout state dict (heads = dim / 64 when
// dim is a multiple of 64, else 1). Throws Error naming the key it needs if one is missing
// or implausible. Check the result with require_state_dict. [O(keys)]
StateDictConfig infer_state_dict_config(const std::vector<NamedShape>& actual);

}  // namespace treemesh
