// ModelConfig presets and JSON.
#include "treemesh/model/model_config.hpp"

#include <nlohmann/json.hpp>

#include "treemesh/error.hpp"

namespace treemesh {

void ModelConfig::validate() const {
  auto need = [](bool ok, const char* what) {
    if (!ok) fail("model config: {}", what);
  };
  need(width > 0 && width <= 16384, "width must be in 1..16384");
  need(depth > 0 && depth <= 256, "depth must be in 1..256");
  need(heads > 0 && heads <= 256, "heads must be in 1..256");
  need(head_dim > 0 && head_dim <= 1024, "head_dim must be in 1..1024");
  need(point_width > 0 && point_width <= 8192, "point_width must be in 1..8192");
  need(latent_queries > 0 && latent_queries <= 65536, "latent_queries must be in 1..65536");
  need(latent_dim > 0 && latent_dim <= 4096, "latent_dim must be in 1..4096");
  need(input_points > 0 && input_points <= (1 << 22), "input_points must be in 1..4194304");
  need(quant_bits >= 5 && quant_bits <= 10, "quant_bits must be in 5..10");
  need(max_seq_len > 3 && max_seq_len <= (1 << 22), "max_seq_len must be in 4..4194304");
  need(width % 2 == 0, "width must be even (sinusoidal positions)");
}

ModelConfig model_preset(const std::string& name) {
  ModelConfig c;  // paper-7bit
  if (name == "paper-7bit") return c;
  if (name == "paper-9bit") {
    c.quant_bits = 9;
    c.input_points = 4096;  // the reference demo's 9-bit setting samples 4096 points by FPS
    return c;
  }
  if (name == "tiny") {
    c.width = 128; c.depth = 4; c.heads = 2; c.head_dim = 64;
    c.point_width = 64; c.latent_queries = 256; c.latent_dim = 32; c.input_points = 2048;
    return c;
  }
  if (name == "small") {
    c.width = 256; c.depth = 6; c.heads = 4; c.head_dim = 64;
    c.point_width = 128; c.latent_queries = 512; c.latent_dim = 64; c.input_points = 4096;
    return c;
  }
  std::string known;
  for (auto& n : model_preset_names()) known += (known.empty() ? "" : ", ") + n;
  fail("unknown model preset '{}' (known: {})", name, known);
}

std::vector<std::string> model_preset_names() { return {"paper-7bit", "paper-9bit", "small", "tiny"}; }

std::string config_to_json(const ModelConfig& c) {
  nlohmann::ordered_json j;
  j["width"] = c.width;
  j["depth"] = c.depth;
  j["heads"] = c.heads;
  j["head_dim"] = c.head_dim;
  j["point_width"] = c.point_width;
  j["latent_queries"] = c.latent_queries;
  j["latent_dim"] = c.latent_dim;
  j["input_points"] = c.input_points;
  j["quant_bits"] = c.quant_bits;
  j["max_seq_len"] = c.max_seq_len;
  return j.dump();
}

ModelConfig config_from_json(const std::string& text, const std::string& where) {
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(text);
  } catch (const std::exception& e) {
    fail("{}: model config: not JSON: {}", where, e.what());
  }
  if (!j.is_object()) fail("{}: model config: expected a JSON object", where);
  ModelConfig c;
  auto get = [&](const char* key, auto& field) {
    auto it = j.find(key);
    if (it == j.end()) return;
    if (!it->is_number_integer()) fail("{}: model config: '{}' must be an integer", where, key);
    field = it->get<std::remove_reference_t<decltype(field)>>();
  };
  get("width", c.width);
  get("depth", c.depth);
  get("heads", c.heads);
  get("head_dim", c.head_dim);
  get("point_width", c.point_width);
  get("latent_queries", c.latent_queries);
  get("latent_dim", c.latent_dim);
  get("input_points", c.input_points);
  get("quant_bits", c.quant_bits);
  get("max_seq_len", c.max_seq_len);
  try {
    c.validate();
  } catch (const Error& e) {
    fail("{}: {}", where, e.what());
  }
  return c;
}

int64_t parameter_count(const ModelConfig& c) {
  const int64_t D = c.width, C = c.point_width, I = c.inner_width(), Q = c.num_classes();
  auto lin = [](int64_t in, int64_t out, bool bias) { return in * out + (bias ? out : 0); };
  int64_t enc = lin(kPointEmbedFeatures + 3, C, true) +
                c.latent_queries * C + 4 * C + lin(C, C, false) + lin(C, 2 * C, false) +
                lin(C, C, true) + 2 * C + lin(C, 8 * C, true) + lin(4 * C, C, true) + 2 * C +
                lin(C, c.latent_dim, true);
  int64_t attn = D + 3 * lin(D, I, false) + lin(I, D, false);
  int64_t ff = D + lin(D, 8 * D, true) + lin(4 * D, D, true);
  int64_t dec = c.depth * (attn + ff) + D;
  int64_t head1 = lin(D, D, true) * 2 + lin(D, Q + 2, true);
  int64_t head2 = lin(2 * D, D, true) + lin(D, D, true) + lin(D, Q, true);
  int64_t head3 = lin(3 * D, D, true) + lin(D, D, true) + lin(D, Q, true);
  int64_t rest = D + C + 2 * lin(2 * C, D, true) + 2 * Q * D + lin(c.latent_dim, D, true);
  return enc + dec + head1 + head2 + head3 + rest;
}

}  // namespace treemesh
