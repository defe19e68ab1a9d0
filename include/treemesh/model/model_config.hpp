#pragma once
// ModelConfig: every size of the TreeMeshGPT network (spec section 4), and the one function
// that lists every state-dict tensor it implies (llm.c's GPT2Config + fill_in_parameter_sizes).
// Everything else - the parameter count, config inference from a checkpoint's shapes, the
// layout check of a weights file, the LibTorch modules' own shapes (tested) - derives from
// expected_state_dict(). No LibTorch here, so tools that only inspect configs stay light.
#include <cstdint>
#include <string>
#include <vector>

#include "treemesh/mesh/up_axis.hpp"

namespace treemesh {

struct ModelConfig {
  int64_t width = 1024;            // D: decoder width
  int64_t depth = 24;              // attention + feed-forward blocks (48 decoder layers)
  int64_t heads = 16;              // decoder attention heads
  int64_t head_dim = 64;           // width of one head (x-transformers default, not D/heads)
  int64_t point_width = 512;       // C: point-encoder width (also PointEmbed output, sos_emb_2)
  int64_t latent_queries = 2048;   // M: learned queries = length of the decoder prefix
  int64_t latent_dim = 64;         // width of the point latents before pc_adapter
  int64_t input_points = 8192;     // points fed to the encoder at inference (not in the shapes)
  int quant_bits = 7;              // q; Q = 2^q classes per coordinate
  int64_t max_seq_len = 30000;     // generation limit on decoder positions (not in the shapes)
  // The up axis of the frame it was trained in (not in the shapes): Z for models trained on
  // treemesh datasets (dataset build turns meshes Z up), Y for the published weights
  // (Objaverse). `generate --up` turns inputs into it. A config without "up" is Z up.
  UpAxis up = UpAxis::Z;

  int64_t num_classes() const { return int64_t{1} << quant_bits; }  // Q
  int64_t stop_class() const { return num_classes(); }              // Q
  int64_t eos_class() const { return num_classes() + 1; }           // Q + 1
  int64_t inner_width() const { return heads * head_dim; }          // I: attention width
  // Sizes any state dict can have: every size positive, quant_bits in 1..16. Throws Error
  // naming the first field out of range. [O(1)]
  void validate_sizes() const;
  // A model treemesh can build and run: validate_sizes() plus the ranges of the tokenizer
  // (quant_bits 5..10) and sane upper bounds. Throws Error naming the field. [O(1)]
  void validate() const;
  bool operator==(const ModelConfig&) const = default;
};

// The limits of one integer field of ModelConfig: what any state dict can hold (shape_min ..
// shape_max) and what treemesh builds and runs (run_min .. run_max).
struct ConfigFieldLimits {
  int64_t shape_min, shape_max, run_min, run_max;
};

// The one list of ModelConfig's integer fields: f(json_name, field, limits) for each, in the
// order of the JSON form (`up`, not an integer, is the JSON form's last field). Config is
// ModelConfig or const ModelConfig. [O(fields)]
template <class Config, class F>
void for_each_size_field(Config& c, F&& f) {
  constexpr int64_t kAny = INT64_MAX;
  f("width", c.width, ConfigFieldLimits{1, kAny, 1, 16384});
  f("depth", c.depth, ConfigFieldLimits{1, kAny, 1, 256});
  f("heads", c.heads, ConfigFieldLimits{1, kAny, 1, 256});
  f("head_dim", c.head_dim, ConfigFieldLimits{1, kAny, 1, 1024});
  f("point_width", c.point_width, ConfigFieldLimits{1, kAny, 1, 8192});
  f("latent_queries", c.latent_queries, ConfigFieldLimits{1, kAny, 1, 65536});
  f("latent_dim", c.latent_dim, ConfigFieldLimits{1, kAny, 1, 4096});
  f("input_points", c.input_points, ConfigFieldLimits{1, kAny, 1, int64_t{1} << 22});
  f("quant_bits", c.quant_bits, ConfigFieldLimits{1, 16, 5, 10});
  f("max_seq_len", c.max_seq_len, ConfigFieldLimits{4, kAny, 4, int64_t{1} << 22});
}

constexpr int64_t kPointEmbedFeatures = 48;  // sin + cos of 3 x 8 frequencies (fixed)
inline constexpr const char* kPointEmbedBasisKey = "pc_encoder.point_embed.basis";

// The PointEmbed basis (3 x 24, row-major): block diagonal, row a holds pi * 2^k (k = 0..7)
// in columns 8a..8a+7, computed in fp32 exactly as the reference (float(pi) * 2^k). It is a
// fixed function, not a learned weight: loaders keep these values whatever a file stores.
// [O(1)]
std::vector<float> point_embed_basis();

// Presets: "paper-7bit", "paper-9bit" (the published shapes), "tiny" (tests and
// memorization: D 128, depth 4, 256 latents), "small" (trains on a 2-core CPU: D 256,
// depth 6, 512 latents, 4096 points), "small-cpu" (small's weights with 128 latents and 2048
// points: the prefix, a fixed cost per sample, is a quarter as long). All are Z up (the
// frame treemesh trains in; a published file's own config says Y). Throws Error for an
// unknown name, listing the known ones.
ModelConfig model_preset(const std::string& name);
std::vector<std::string> model_preset_names();

// {"width":1024,...}; from_json accepts missing fields (defaults = paper-7bit) and throws
// Error "WHERE: model config: ..." for wrong types or values (validate_sizes()). [O(1)]
std::string config_to_json(const ModelConfig& c);
ModelConfig config_from_json(const std::string& json, const std::string& where);
// "D=1024 depth=24 heads=16x64 C=512 latents=2048x64 q=7" [O(1)]
std::string describe(const ModelConfig& c);

// Multiply-add FLOPs (2 per MAC) of one sample's training forward with a decoder sequence
// of n positions: the matrix products only (element-wise work is not counted), attention
// counted over the pairs the mask allows (prefix x prefix, sequence x prefix, causal
// sequence x sequence). A training step costs about 3x the forward (backward ~2x). [O(1)]
struct ForwardFlops {
  double encoder = 0;            // point embedding, cross-attention, feed-forward, to_latent, adapter
  double embed = 0;              // input embeddings (PointEmbed of the edge vertices, fc_edges)
  double decoder_linear = 0;     // q, k, v, out and feed-forward over prefix + sequence
  double decoder_attention = 0;  // scores and weighted sums
  double heads = 0;              // the z, y, x heads
  double total() const { return encoder + embed + decoder_linear + decoder_attention + heads; }
};
ForwardFlops forward_flops(const ModelConfig& c, int64_t n);

struct NamedShape {
  std::string name;
  std::vector<int64_t> shape;
  bool buffer = false;  // a registered buffer (the PointEmbed basis), not a parameter
};

// All state-dict entries with their shapes, in PyTorch's state_dict() order (291 for the
// published depth 24). Throws Error if !validate_sizes(). [O(depth)]
std::vector<NamedShape> expected_state_dict(const ModelConfig& c);
// Elements of all non-buffer entries of expected_state_dict(c) (the basis is not counted).
// [O(depth)]
int64_t parameter_count(const ModelConfig& c);

// The config of a reference-layout state dict from its shapes: everything but heads,
// input_points and max_seq_len is visible. The attention width I (to_q rows) is split into
// heads of `heads_hint` when given and it divides I, else into heads of 64 (the reference's
// head width) when 64 divides I, else into one head. input_points: 8192 below 9 bits, 4096
// from 9 bits (the reference demo's settings). The result satisfies validate_sizes() but is
// not checked against the other shapes: do that with require_state_dict. Throws Error
// "cannot infer the model config: ..." naming the key it needs. [O(keys)]
ModelConfig infer_model_config(const std::vector<NamedShape>& shapes, int64_t heads_hint = 0);

}  // namespace treemesh
