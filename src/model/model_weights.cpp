// Weights loading with key/shape checks and config inference.
#include "treemesh/model/model_weights.hpp"

#include <map>

#include "treemesh/error.hpp"
#include "treemesh/ckpt/dtype.hpp"
#include "treemesh/ckpt/state_dict_layout.hpp"
#include "treemesh/ckpt/weights_file.hpp"
#include "treemesh/ckpt/weights_source.hpp"
#include "treemesh/version.hpp"

namespace treemesh {

namespace {

const std::vector<int64_t>* find_shape(const std::map<std::string, std::vector<int64_t>>& m, const std::string& k) {
  auto it = m.find(k);
  return it == m.end() ? nullptr : &it->second;
}

}  // namespace

ModelConfig infer_config(const KeyShapes& shapes, const std::string& where) {
  std::map<std::string, std::vector<int64_t>> m(shapes.begin(), shapes.end());
  auto need = [&](const std::string& key, size_t dims) -> const std::vector<int64_t>& {
    auto* s = find_shape(m, key);
    if (!s) fail("{}: cannot infer model config: missing {}", where, key);
    if (s->size() != dims) fail("{}: cannot infer model config: {} has {} dims, expected {}", where, key, s->size(), dims);
    return *s;
  };
  ModelConfig c;
  c.width = need("sos_emb", 1)[0];
  c.point_width = need("sos_emb_2", 1)[0];
  c.latent_queries = need("pc_encoder.Q", 2)[0];
  c.latent_dim = need("pc_adapter.weight", 2)[1];
  const int64_t Q = need("coord1_emb.weight", 2)[0];
  int bits = 0;
  while ((int64_t{1} << bits) < Q) ++bits;
  if ((int64_t{1} << bits) != Q) fail("{}: cannot infer model config: coord1_emb has {} rows, not a power of 2", where, Q);
  c.quant_bits = bits;
  c.input_points = bits >= 9 ? 4096 : 8192;
  int64_t depth = 0;
  while (find_shape(m, "decoder.layers." + std::to_string(2 * depth) + ".1.to_q.weight")) ++depth;
  if (depth == 0) fail("{}: cannot infer model config: missing decoder.layers.0.1.to_q.weight", where);
  c.depth = depth;
  const int64_t inner = need("decoder.layers.0.1.to_q.weight", 2)[0];
  c.head_dim = 64;
  if (inner % 64 != 0) fail("{}: cannot infer model config: attention width {} is not a multiple of 64", where, inner);
  c.heads = inner / 64;
  try {
    c.validate();
  } catch (const Error& e) {
    fail("{}: inferred {}", where, e.what());
  }
  return c;
}

KeyShapes layout_of(TreeMeshGPTImpl& m) {
  KeyShapes out;
  for (auto& [k, t] : model_state(m)) out.emplace_back(k, t.sizes().vec());
  return out;
}

void check_layout(const KeyShapes& file, const KeyShapes& model, const std::string& where) {
  std::map<std::string, std::vector<int64_t>> f(file.begin(), file.end()), mm(model.begin(), model.end());
  std::vector<std::string> missing, unexpected, wrong;
  for (auto& [k, s] : model) {
    auto* fs = find_shape(f, k);
    if (!fs) missing.push_back(k);
    else if (*fs != s) wrong.push_back(fmt::format("{} {} (model {})", k, shape_string(*fs), shape_string(s)));
  }
  for (auto& [k, s] : file)
    if (!mm.count(k)) unexpected.push_back(k);
  if (missing.empty() && unexpected.empty() && wrong.empty()) return;
  auto list = [](const std::vector<std::string>& v) {
    std::string s;
    for (size_t i = 0; i < v.size() && i < 4; ++i) s += (i ? ", " : "") + v[i];
    if (v.size() > 4) s += fmt::format(", ... ({} in all)", v.size());
    return s;
  };
  std::string msg = fmt::format("{}: state dict does not match the model", where);
  if (!missing.empty()) msg += fmt::format("; {} missing: {}", missing.size(), list(missing));
  if (!unexpected.empty()) msg += fmt::format("; {} unexpected: {}", unexpected.size(), list(unexpected));
  if (!wrong.empty()) msg += fmt::format("; {} wrong shape: {}", wrong.size(), list(wrong));
  throw Error(msg);
}

namespace {

DType file_dtype(torch::Dtype t) {
  if (t == torch::kFloat) return DType::Float32;
  if (t == torch::kBFloat16) return DType::BFloat16;
  if (t == torch::kHalf) return DType::Float16;
  fail("weights: cannot store dtype {}", c10::toString(t));
}

// The config of a weights source: a .tmw written by treemesh carries "model_config"
// (exact, heads included); otherwise it is inferred from the shapes.
ModelConfig source_config(const WeightsSource& src) {
  if (src.config().contains("model_config")) return config_from_json(src.config().at("model_config").dump(), src.path());
  KeyShapes shapes;
  for (auto& t : src.tensors()) shapes.emplace_back(t.name, t.shape);
  return infer_config(shapes, src.path());
}

}  // namespace

LoadedModel load_model(const std::string& path, const LoadOptions& opt) {
  if (opt.dtype != torch::kFloat && opt.dtype != torch::kBFloat16)
    fail("{}: weights can be loaded as float32 or bfloat16 only", path);
  auto src = WeightsSource::open(path);
  LoadedModel out;
  out.format = src.format() == WeightsFormat::Tmw ? "tmw" : "torch";
  out.file_config = src.config();
  out.config = source_config(src);
  if (opt.expect && !(*opt.expect == out.config))
    fail("{}: model config {} does not match the expected {}", path, config_to_json(out.config),
         config_to_json(*opt.expect));
  KeyShapes shapes;
  for (auto& t : src.tensors()) shapes.emplace_back(t.name, t.shape);
  torch::NoGradGuard no_grad;
  out.model = TreeMeshGPT(out.config);
  check_layout(shapes, layout_of(*out.model), path);
  out.model->to_dtype(opt.dtype);
  std::map<std::string, torch::Tensor> dst;
  for (auto& [k, t] : model_state(*out.model)) dst[k] = t;
  for (auto& rec : src.tensors()) {
    torch::Tensor& p = dst.at(rec.name);
    if (!dtype_is_floating(rec.dtype)) fail("{}: tensor {} has non-floating dtype {}", path, rec.name, dtype_name(rec.dtype));
    // one tensor at a time, converted while copying straight into the parameter
    src.read_as(rec, file_dtype(p.scalar_type()), p.data_ptr(), size_t(p.numel()) * p.element_size());
  }
  if (opt.device != torch::Device(torch::kCPU)) out.model->to(opt.device);
  out.model->eval();
  return out;
}

void save_model(TreeMeshGPTImpl& model, const std::string& path, const nlohmann::json& extra) {
  torch::NoGradGuard no_grad;
  const ModelConfig& c = model.config();
  nlohmann::json config = extra.is_object() ? extra : nlohmann::json::object();
  config["format"] = "treemesh-weights";
  config["treemesh_version"] = kVersion;
  config["model_config"] = nlohmann::json::parse(config_to_json(c));
  StateDictConfig sd;
  sd.dim = c.width;
  sd.depth = c.depth;
  sd.heads = c.heads;
  sd.point_dim = c.point_width;
  sd.num_latents = c.latent_queries;
  sd.latent_dim = c.latent_dim;
  sd.quant_bits = c.quant_bits;
  config["state_dict_config"] = sd;
  auto state = model_state(model);
  std::vector<WeightsTensor> table;
  for (auto& [k, t] : state) {
    WeightsTensor w;
    w.name = k;
    w.dtype = file_dtype(t.scalar_type());
    w.shape = t.sizes().vec();
    table.push_back(w);
  }
  WeightsWriter out(path, config, table);
  for (auto& [k, t] : state) {
    auto host = t.detach().to(torch::kCPU).contiguous();
    out.write_next(host.data_ptr(), size_t(host.numel()) * host.element_size());
  }
  out.finish();
}

LoadedModel load_model_spec(const std::string& spec, const LoadOptions& opt) {
  if (spec.rfind("random:", 0) == 0) {
    std::string rest = spec.substr(7), preset = rest;
    uint64_t seed = 0;
    if (auto colon = rest.find(':'); colon != std::string::npos) {
      preset = rest.substr(0, colon);
      try {
        seed = std::stoull(rest.substr(colon + 1));
      } catch (...) {
        fail("--model {}: seed must be an integer", spec);
      }
    }
    LoadedModel out;
    out.format = "random";
    out.config = model_preset(preset);
    torch::manual_seed(seed);
    out.model = TreeMeshGPT(out.config);
    out.model->to_dtype(opt.dtype);
    if (opt.device != torch::Device(torch::kCPU)) out.model->to(opt.device);
    out.model->eval();
    return out;
  }
  return load_model(spec, opt);
}

}  // namespace treemesh
