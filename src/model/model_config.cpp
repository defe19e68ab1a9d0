// ModelConfig: presets, JSON, the state-dict layout it implies, and inference from shapes.
#include "treemesh/util/json_limits.hpp"
#include "treemesh/model/model_config.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <unordered_map>

#include <nlohmann/json.hpp>

#include "treemesh/util/dtype.hpp"
#include "treemesh/error.hpp"

namespace treemesh {

void ModelConfig::validate_sizes() const {
  for_each_size_field(*this, [](const char* name, int64_t v, const ConfigFieldLimits& l) {
    if (v >= l.shape_min && v <= l.shape_max) return;
    if (l.shape_max != INT64_MAX) fail("model config: {} must be in {}..{}", name, l.shape_min, l.shape_max);
    if (l.shape_min == 1) fail("model config: {} must be positive", name);
    fail("model config: {} must be at least {}", name, l.shape_min);
  });
}

void ModelConfig::validate() const {
  validate_sizes();
  for_each_size_field(*this, [](const char* name, int64_t v, const ConfigFieldLimits& l) {
    if (v < l.run_min || v > l.run_max) fail("model config: {} must be in {}..{}", name, l.run_min, l.run_max);
  });
  if (width % 2 != 0) fail("model config: width must be even (sinusoidal positions)");
}

std::vector<float> point_embed_basis() {
  const int64_t per_axis = kPointEmbedFeatures / 6, cols = kPointEmbedFeatures / 2;  // 8, 24
  std::vector<float> b(3 * cols, 0.f);
  for (int64_t axis = 0; axis < 3; ++axis)
    for (int64_t k = 0; k < per_axis; ++k)
      b[axis * cols + axis * per_axis + k] = static_cast<float>(std::ldexp(1.0, int(k))) * static_cast<float>(M_PI);
  return b;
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
  if (name == "small" || name == "small-cpu") {
    c.width = 256; c.depth = 6; c.heads = 4; c.head_dim = 64;
    c.point_width = 128; c.latent_queries = 512; c.latent_dim = 64; c.input_points = 4096;
    if (name == "small-cpu") c.latent_queries = 128, c.input_points = 2048;
    return c;
  }
  std::string known;
  for (auto& n : model_preset_names()) known += (known.empty() ? "" : ", ") + n;
  fail("unknown model preset '{}' (known: {})", name, known);
}

std::vector<std::string> model_preset_names() { return {"paper-7bit", "paper-9bit", "small", "small-cpu", "tiny"}; }

ForwardFlops forward_flops(const ModelConfig& c, int64_t n) {
  const double D = double(c.width), C = double(c.point_width), I = double(c.inner_width());
  const double M = double(c.latent_queries), Np = double(c.input_points), L = double(c.latent_dim);
  const double Q = double(c.num_classes()), N = double(n), F = double(kPointEmbedFeatures + 3);
  const double T = M + N;  // decoder positions
  ForwardFlops f;
  // PointEmbed MLP over the points; q over the queries, k and v over the points; scores and
  // sums; out; the GEGLU feed-forward (C -> 8C, 4C -> C); to_latent; pc_adapter
  f.encoder = 2 * (Np * F * C + M * C * C + Np * C * 2 * C + 2 * M * Np * C + M * C * C + M * 12 * C * C +
                   M * C * L + M * L * D);
  f.embed = 2 * (2 * N * F * C + 2 * N * 2 * C * D);  // two PointEmbeds, fc_edges and fc_edges_2
  f.decoder_linear = 2 * double(c.depth) * T * (4 * D * I + 12 * D * D);
  const double pairs = M * M + N * M + N * (N + 1) / 2;
  f.decoder_attention = 2 * double(c.depth) * 2 * pairs * I;
  f.heads = 2 * N * ((D * D + D * D + D * (Q + 2)) + (2 * D * D + D * D + D * Q) + (3 * D * D + D * D + D * Q));
  return f;
}

std::string config_to_json(const ModelConfig& c) {
  nlohmann::ordered_json j;
  for_each_size_field(c, [&](const char* name, auto v, const ConfigFieldLimits&) { j[name] = v; });
  j["up"] = to_string(c.up);
  return j.dump();
}

ModelConfig config_from_json(const std::string& text, const std::string& where) {
  const nlohmann::json j = parse_untrusted_json(text, where + ": model config");
  if (!j.is_object()) fail("{}: model config: expected a JSON object", where);
  ModelConfig c;
  auto get = [&](const char* key, auto& field) {
    auto it = j.find(key);
    if (it == j.end()) return;
    using T = std::remove_reference_t<decltype(field)>;
    if (!it->is_number_integer() || (it->is_number_unsigned() && it->get<uint64_t>() > uint64_t(INT64_MAX)))
      fail("{}: model config: '{}' must be an integer", where, key);
    const int64_t v = it->get<int64_t>();
    if (v < int64_t(std::numeric_limits<T>::min()) || v > int64_t(std::numeric_limits<T>::max()))
      fail("{}: model config: '{}' = {} is out of range", where, key, v);
    field = static_cast<T>(v);
  };
  for_each_size_field(c, [&](const char* name, auto& field, const ConfigFieldLimits&) { get(name, field); });
  if (auto it = j.find("up"); it != j.end()) {
    if (!it->is_string() || (*it != "y" && *it != "z")) fail("{}: model config: 'up' must be \"y\" or \"z\"", where);
    c.up = parse_up_axis(it->get<std::string>());
  }
  try {
    c.validate_sizes();
  } catch (const Error& e) {
    fail("{}: {}", where, e.what());
  }
  return c;
}

std::string describe(const ModelConfig& c) {
  return fmt::format("D={} depth={} heads={}x{} C={} latents={}x{} q={}", c.width, c.depth, c.heads, c.head_dim,
                     c.point_width, c.latent_queries, c.latent_dim, c.quant_bits);
}

std::vector<NamedShape> expected_state_dict(const ModelConfig& c) {
  try {
    c.validate_sizes();
  } catch (const Error& e) {
    fail("invalid model sizes ({}): {}", describe(c), e.what());
  }
  const int64_t D = c.width, C = c.point_width, I = c.inner_width(), Q = c.num_classes();
  std::vector<NamedShape> k;
  auto add = [&](std::string name, std::vector<int64_t> shape, bool buffer = false) {
    k.push_back({std::move(name), std::move(shape), buffer});
  };
  auto linear = [&](const std::string& name, int64_t in, int64_t out, bool bias = true) {
    add(name + ".weight", {out, in});
    if (bias) add(name + ".bias", {out});
  };
  // Top-level parameters come before child modules in state_dict() order.
  add("sos_emb", {D});
  add("sos_emb_2", {C});
  linear("fc_edges", 2 * C, D);    // cat(PointEmbed(u), PointEmbed(v))
  linear("fc_edges_2", 2 * C, D);  // cat(PointEmbed(a), sos_emb_2)
  for (int64_t i = 0; i < c.depth; ++i) {
    const std::string a = fmt::format("decoder.layers.{}", 2 * i), f = fmt::format("decoder.layers.{}", 2 * i + 1);
    add(a + ".0.0.gamma", {D});
    for (const char* p : {".1.to_q", ".1.to_k", ".1.to_v"}) linear(a + p, D, I, false);
    linear(a + ".1.to_out", I, D, false);
    add(f + ".0.0.gamma", {D});
    linear(f + ".1.ff.0.proj", D, 8 * D);  // GEGLU: value and gate halves
    linear(f + ".1.ff.2", 4 * D, D);
  }
  add("decoder.final_norm.gamma", {D});
  linear("head_coord1.0", D, D);
  linear("head_coord1.2", D, D);
  linear("head_coord1.4", D, Q + 2);  // Q classes + STOP + EOS
  add("coord1_emb.weight", {Q, D});
  linear("head_coord2.0", 2 * D, D);
  linear("head_coord2.2", D, D);
  linear("head_coord2.4", D, Q);
  add("coord2_emb.weight", {Q, D});
  linear("head_coord3.0", 3 * D, D);
  linear("head_coord3.2", D, D);
  linear("head_coord3.4", D, Q);
  add("pc_encoder.Q", {c.latent_queries, C});
  add(kPointEmbedBasisKey, {3, kPointEmbedFeatures / 2}, true);
  linear("pc_encoder.point_embed.mlp", kPointEmbedFeatures + 3, C);
  const std::string b = "pc_encoder.cross_attend_blocks";
  add(b + ".0.norm.weight", {C});
  add(b + ".0.norm.bias", {C});
  add(b + ".0.norm_context.weight", {C});
  add(b + ".0.norm_context.bias", {C});
  linear(b + ".0.fn.to_q", C, C, false);
  linear(b + ".0.fn.to_kv", C, 2 * C, false);
  linear(b + ".0.fn.to_out", C, C);
  add(b + ".1.norm.weight", {C});
  add(b + ".1.norm.bias", {C});
  linear(b + ".1.fn.net.0", C, 8 * C);
  linear(b + ".1.fn.net.2", 4 * C, C);
  add("pc_encoder.to_latent.0.weight", {C});
  add("pc_encoder.to_latent.0.bias", {C});
  linear("pc_encoder.to_latent.1", C, c.latent_dim);
  linear("pc_adapter", c.latent_dim, D);
  return k;
}

int64_t parameter_count(const ModelConfig& c) {
  int64_t n = 0;
  for (const auto& e : expected_state_dict(c))
    if (!e.buffer) n += shape_numel(e.shape);
  return n;
}

ModelConfig infer_model_config(const std::vector<NamedShape>& shapes, int64_t heads_hint) {
  std::unordered_map<std::string, const std::vector<int64_t>*> by;
  int64_t max_layer = -1;
  const std::string layers = "decoder.layers.";
  for (const auto& a : shapes) {
    by[a.name] = &a.shape;
    if (a.name.rfind(layers, 0) == 0) {
      const size_t end = a.name.find('.', layers.size());
      const std::string idx = a.name.substr(layers.size(), end - layers.size());
      if (!idx.empty() && idx.size() < 7 && idx.find_first_not_of("0123456789") == std::string::npos)
        max_layer = std::max<int64_t>(max_layer, std::stoll(idx));
    }
  }
  auto dim = [&](const char* key, size_t ndim, size_t axis) {
    auto it = by.find(key);
    if (it == by.end()) fail("cannot infer the model config: no '{}' in the state dict", key);
    if (it->second->size() != ndim || (*it->second)[axis] <= 0)
      fail("cannot infer the model config: '{}' has shape {}", key, shape_string(*it->second));
    return (*it->second)[axis];
  };
  ModelConfig c;
  c.width = dim("sos_emb", 1, 0);
  c.point_width = dim("pc_encoder.Q", 2, 1);
  c.latent_queries = dim("pc_encoder.Q", 2, 0);
  c.latent_dim = dim("pc_encoder.to_latent.1.weight", 2, 0);
  if (max_layer < 0) fail("cannot infer the model config: no decoder.layers.* keys");
  if (max_layer % 2 == 0)
    fail("cannot infer the model config: decoder.layers has {} entries (must be attention/ff pairs)", max_layer + 1);
  c.depth = (max_layer + 1) / 2;
  const int64_t inner = dim("decoder.layers.0.1.to_q.weight", 2, 0);
  c.heads = (heads_hint > 0 && inner % heads_hint == 0) ? heads_hint : inner % 64 == 0 ? inner / 64 : 1;
  c.head_dim = inner / c.heads;
  const int64_t classes = dim("head_coord1.4.weight", 2, 0) - 2;
  int bits = 1;
  while (bits < 16 && (int64_t{1} << bits) < classes) ++bits;
  if ((int64_t{1} << bits) != classes)
    fail("cannot infer the model config: head_coord1.4.weight has {} rows, not 2^q + 2 (q in 1..16)", classes + 2);
  c.quant_bits = bits;
  c.input_points = bits >= 9 ? 4096 : 8192;
  return c;
}

}  // namespace treemesh
