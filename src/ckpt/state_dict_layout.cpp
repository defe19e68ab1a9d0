// The reference state-dict layout, its validator and config inference from shapes.
#include "treemesh/ckpt/state_dict_layout.hpp"

#include <unordered_map>

#include "treemesh/error.hpp"
#include "treemesh/ckpt/dtype.hpp"

namespace treemesh {

void to_json(nlohmann::json& j, const StateDictConfig& c) {
  j = nlohmann::json{{"dim", c.dim}, {"depth", c.depth}, {"heads", c.heads}, {"point_dim", c.point_dim},
                     {"num_latents", c.num_latents}, {"latent_dim", c.latent_dim}, {"quant_bits", c.quant_bits}};
}

void from_json(const nlohmann::json& j, StateDictConfig& c) {
  auto take = [&](const char* k, auto& field) {
    if (j.contains(k)) field = j.at(k).get<std::decay_t<decltype(field)>>();
  };
  take("dim", c.dim);
  take("depth", c.depth);
  take("heads", c.heads);
  take("point_dim", c.point_dim);
  take("num_latents", c.num_latents);
  take("latent_dim", c.latent_dim);
  take("quant_bits", c.quant_bits);
}

std::string describe(const StateDictConfig& c) {
  return fmt::format("D={} depth={} heads={} C={} latents={}x{} q={}", c.dim, c.depth, c.heads, c.point_dim,
                     c.num_latents, c.latent_dim, c.quant_bits);
}

StateDictConfig reference_state_dict_config(int quant_bits) {
  StateDictConfig c;
  c.quant_bits = quant_bits;
  return c;
}

std::vector<NamedShape> expected_state_dict(const StateDictConfig& c) {
  if (c.dim <= 0 || c.depth <= 0 || c.point_dim <= 0 || c.num_latents <= 0 || c.latent_dim <= 0 ||
      c.quant_bits <= 0 || c.quant_bits > 16)
    fail("invalid model sizes: {}", describe(c));
  const int64_t D = c.dim, C = c.point_dim, Q = int64_t{1} << c.quant_bits;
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
    for (const char* p : {".1.to_q", ".1.to_k", ".1.to_v", ".1.to_out"}) linear(a + p, D, D, false);
    add(f + ".0.0.gamma", {D});
    linear(f + ".1.ff.0.proj", D, 8 * D);
    linear(f + ".1.ff.2", 4 * D, D);
  }
  add("decoder.final_norm.gamma", {D});
  linear("head_coord1.0", D, D);
  linear("head_coord1.2", D, D);
  linear("head_coord1.4", D, Q + 2);
  add("coord1_emb.weight", {Q, D});
  linear("head_coord2.0", 2 * D, D);
  linear("head_coord2.2", D, D);
  linear("head_coord2.4", D, Q);
  add("coord2_emb.weight", {Q, D});
  linear("head_coord3.0", 3 * D, D);
  linear("head_coord3.2", D, D);
  linear("head_coord3.4", D, Q);
  add("pc_encoder.Q", {c.num_latents, C});
  add("pc_encoder.point_embed.basis", {3, 24}, true);
  linear("pc_encoder.point_embed.mlp", 51, C);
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

int64_t parameter_count(const StateDictConfig& c) {
  int64_t n = 0;
  for (const auto& e : expected_state_dict(c))
    if (!e.buffer) n += shape_numel(e.shape);
  return n;
}

std::string LayoutCheck::message() const {
  if (ok()) return "ok";
  std::vector<std::string> parts;
  auto list = [](const std::vector<std::string>& names) {
    std::string s;
    for (const auto& n : names) s += (s.empty() ? "" : ", ") + n;
    return s;
  };
  if (!missing.empty()) parts.push_back(fmt::format("{} missing ({})", missing.size(), list(missing)));
  if (!unexpected.empty()) parts.push_back(fmt::format("{} unexpected ({})", unexpected.size(), list(unexpected)));
  if (!wrong_shape.empty()) {
    std::vector<std::string> w;
    for (const auto& x : wrong_shape)
      w.push_back(fmt::format("{}: expected {} got {}", x.name, shape_string(x.expected), shape_string(x.actual)));
    parts.push_back(fmt::format("{} wrong shape ({})", wrong_shape.size(), list(w)));
  }
  std::string s;
  for (const auto& p : parts) s += (s.empty() ? "" : "; ") + p;
  return s;
}

LayoutCheck check_state_dict(const std::vector<NamedShape>& actual, const std::vector<NamedShape>& expected) {
  std::unordered_map<std::string, const NamedShape*> want;
  for (const auto& e : expected) want[e.name] = &e;
  std::unordered_map<std::string, const NamedShape*> have;
  LayoutCheck r;
  for (const auto& a : actual) {
    have[a.name] = &a;
    auto it = want.find(a.name);
    if (it == want.end()) r.unexpected.push_back(a.name);
    else if (it->second->shape != a.shape) r.wrong_shape.push_back({a.name, it->second->shape, a.shape});
  }
  for (const auto& e : expected)
    if (!have.count(e.name)) r.missing.push_back(e.name);
  return r;
}

void require_state_dict(const std::vector<NamedShape>& actual, const StateDictConfig& c, const std::string& what) {
  const LayoutCheck r = check_state_dict(actual, expected_state_dict(c));
  if (!r.ok()) fail("{}: state dict does not match {}: {}", what, describe(c), r.message());
}

StateDictConfig infer_state_dict_config(const std::vector<NamedShape>& actual) {
  std::unordered_map<std::string, const std::vector<int64_t>*> by;
  int64_t max_layer = -1;
  const std::string layers = "decoder.layers.";
  for (const auto& a : actual) {
    by[a.name] = &a.shape;
    if (a.name.rfind(layers, 0) == 0) {
      size_t end = a.name.find('.', layers.size());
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
  StateDictConfig c;
  c.dim = dim("sos_emb", 1, 0);
  c.heads = c.dim % 64 == 0 ? c.dim / 64 : 1;
  c.point_dim = dim("pc_encoder.Q", 2, 1);
  c.num_latents = dim("pc_encoder.Q", 2, 0);
  c.latent_dim = dim("pc_encoder.to_latent.1.weight", 2, 0);
  if (max_layer < 0) fail("cannot infer the model config: no decoder.layers.* keys");
  if (max_layer % 2 == 0)
    fail("cannot infer the model config: decoder.layers has {} entries (must be attention/ff pairs)", max_layer + 1);
  c.depth = (max_layer + 1) / 2;
  const int64_t classes = dim("head_coord1.4.weight", 2, 0) - 2;
  int bits = 0;
  while (bits < 16 && (int64_t{1} << bits) < classes) ++bits;
  if ((int64_t{1} << bits) != classes)
    fail("cannot infer the model config: head_coord1.4.weight has {} rows, not 2^q + 2", classes + 2);
  c.quant_bits = bits;
  return c;
}

}  // namespace treemesh
