#pragma once
// ModelConfig: every size of the TreeMeshGPT network (spec section 4), named presets, and
// JSON (de)serialization. No LibTorch here, so tools that only inspect configs stay light.
#include <cstdint>
#include <string>
#include <vector>

namespace treemesh {

struct ModelConfig {
  int64_t width = 1024;            // D: decoder width
  int64_t depth = 24;              // attention + feed-forward blocks (48 decoder layers)
  int64_t heads = 16;              // decoder attention heads
  int64_t head_dim = 64;           // width of one head (x-transformers default, not D/heads)
  int64_t point_width = 512;       // C: point-encoder width (also PointEmbed output, sos_emb_2)
  int64_t latent_queries = 2048;   // M: learned queries = length of the decoder prefix
  int64_t latent_dim = 64;         // width of the point latents before pc_adapter
  int64_t input_points = 8192;     // points fed to the encoder at inference
  int quant_bits = 7;              // q; Q = 2^q classes per coordinate
  int64_t max_seq_len = 30000;     // generation limit on decoder positions (reference 30000)

  int64_t num_classes() const { return int64_t{1} << quant_bits; }  // Q
  int64_t stop_class() const { return num_classes(); }              // Q
  int64_t eos_class() const { return num_classes() + 1; }           // Q + 1
  int64_t inner_width() const { return heads * head_dim; }
  // Throws Error naming the first field out of range.
  void validate() const;
  bool operator==(const ModelConfig&) const = default;
};

constexpr int64_t kPointEmbedFeatures = 48;  // sin + cos of 3 x 8 frequencies (fixed)

// Presets: "paper-7bit", "paper-9bit" (the published shapes), "tiny" (tests and
// memorization: D 128, depth 4, 256 latents), "small" (trains on a 2-core CPU: D 256,
// depth 6, 512 latents). Throws Error for an unknown name, listing the known ones.
ModelConfig model_preset(const std::string& name);
std::vector<std::string> model_preset_names();

// {"width":1024,...}; from_json accepts missing fields (defaults = paper-7bit) and throws
// Error "WHERE: model config: ..." for wrong types or values. [O(1)]
std::string config_to_json(const ModelConfig& c);
ModelConfig config_from_json(const std::string& json, const std::string& where);

// Parameter count of the whole model (encoder included). [O(1)]
int64_t parameter_count(const ModelConfig& c);

}  // namespace treemesh
