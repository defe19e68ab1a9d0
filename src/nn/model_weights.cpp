// Weights loading with key/shape checks and config inference.
#include "treemesh/nn/model_weights.hpp"

#include <map>

#include "treemesh/error.hpp"
#include "treemesh/util/dtype.hpp"
#include "treemesh/ckpt/int8_weights.hpp"
#include "treemesh/ckpt/state_dict_layout.hpp"
#include "treemesh/ckpt/weights_file.hpp"
#include "treemesh/ckpt/safetensors_file.hpp"
#include "treemesh/ckpt/weights_source.hpp"
#include "treemesh/version.hpp"

namespace treemesh {

std::vector<NamedShape> layout_of(TreeMeshGPTImpl& m) {
  std::vector<NamedShape> out;
  for (auto& [k, t] : model_state(m)) out.push_back({k, t.sizes().vec(), k == kPointEmbedBasisKey});
  return out;
}

namespace {

torch::Dtype torch_dtype(DType t) {
  if (t == DType::Float32) return torch::kFloat;
  if (t == DType::BFloat16) return torch::kBFloat16;
  if (t == DType::Float16) return torch::kHalf;
  fail("weights: cannot store dtype {}", dtype_name(t));
}

DType file_dtype(torch::Dtype t) {
  if (t == torch::kFloat) return DType::Float32;
  if (t == torch::kBFloat16) return DType::BFloat16;
  if (t == torch::kHalf) return DType::Float16;
  fail("weights: cannot store dtype {}", c10::toString(t));
}

}  // namespace

LoadedModel load_model(const std::string& path, const LoadOptions& opt) {
  if (opt.dtype != torch::kFloat && opt.dtype != torch::kBFloat16)
    fail("{}: weights can be loaded as float32 or bfloat16 only", path);
  auto src = WeightsSource::open(path);
  LoadedModel out;
  out.format = src.format() == WeightsFormat::Tmw ? "tmw" : src.format() == WeightsFormat::Safetensors ? "safetensors" : "torch";
  out.file_config = src.config();
  out.config = src.model_config();
  try {
    out.config.validate();
  } catch (const Error& e) {
    fail("{}: {}", path, e.what());
  }
  if (opt.expect && !(*opt.expect == out.config))
    fail("{}: model config {} does not match the expected {}", path, config_to_json(out.config),
         config_to_json(*opt.expect));
  require_state_dict(src.named_shapes(), out.config, path);
  src.check_point_embed_basis();
  torch::NoGradGuard no_grad;
  out.model = TreeMeshGPT(out.config);
  out.model->to_dtype(opt.dtype);
  std::map<std::string, torch::Tensor> dst;
  for (auto& [k, t] : model_state(*out.model)) dst[k] = t;
  // int8 weights decode with the int8 kernel as stored when the model runs in bf16 on the CPU
  // (every ISA has the kernel); otherwise (fp32, another device) the model holds their dequantized values.
  const bool int8_decode = src.has_int8_weights() && opt.dtype == torch::kBFloat16 &&
                           opt.device == torch::Device(torch::kCPU);
  for (auto& rec : src.tensors()) {
    if (rec.name == kPointEmbedBasisKey) continue;  // the model already holds the exact values
    torch::Tensor& p = dst.at(rec.name);
    const SourceTensor* scale = src.int8_scale(rec);
    if (rec.dtype == DType::Int8 && !scale)
      fail("{}: int8 weights '{}' have no scale tensor '{}' (float32 [{}])", path, rec.name,
           int8_scale_name(rec.name), rec.shape.empty() ? 0 : rec.shape[0]);
    if (!dtype_is_floating(rec.dtype) && !scale)
      fail("{}: tensor {} has non-floating dtype {}", path, rec.name, dtype_name(rec.dtype));
    if (scale && int8_decode) {  // read once: the int8 values for the kernel, dequantized for the rest
      auto Wq = torch::empty(p.sizes(), torch::kInt8), s = torch::empty({p.size(0)}, torch::kFloat);
      src.read(rec, Wq.data_ptr(), size_t(Wq.numel()));
      src.read(*scale, s.data_ptr(), size_t(s.numel()) * sizeof(float));
      dequantize_rows_int8(Wq.data_ptr<int8_t>(), s.data_ptr<float>(), p.size(0), p.size(1), DType::BFloat16,
                           p.data_ptr());
      out.model->decode_state().use_int8(p, Wq, s);
      ++out.int8_tensors;
      continue;
    }
    // one tensor at a time, converted while copying straight into the parameter
    src.read_as(rec, file_dtype(p.scalar_type()), p.data_ptr(), size_t(p.numel()) * p.element_size());
  }
  if (opt.device != torch::Device(torch::kCPU)) out.model->to(opt.device);
  out.model->eval();
  return out;
}

void save_model(TreeMeshGPTImpl& model, const std::string& path, const nlohmann::json& extra,
                std::optional<DType> dtype) {
  torch::NoGradGuard no_grad;
  nlohmann::json config = extra.is_object() ? extra : nlohmann::json::object();
  config["format"] = "treemesh-weights";
  config["treemesh_version"] = kVersion;
  config["model_config"] = nlohmann::json::parse(config_to_json(model.config()));
  if (dtype) config["dtype"] = dtype_name(*dtype);
  auto state = model_state(model);
  std::vector<WeightsTensor> table;
  for (auto& [k, t] : state) {
    WeightsTensor w;
    w.name = k;
    const DType have = file_dtype(t.scalar_type());
    w.dtype = stored_dtype(k, have, dtype.value_or(have));
    w.shape = t.sizes().vec();
    table.push_back(w);
  }
  // PATH.safetensors: the hub's format, the config in __metadata__ as convert-weights writes
  // it; anything else: .tmw.
  const bool st = path.size() > 12 && path.compare(path.size() - 12, 12, ".safetensors") == 0;
  std::optional<WeightsWriter> tmw_out;
  std::optional<SafetensorsWriter> st_out;
  if (st) {
    std::vector<SafetensorsWriter::Spec> specs;
    for (const auto& w : table) specs.push_back({w.name, w.dtype, w.shape});
    st_out.emplace(path, specs, std::map<std::string, std::string>{{"format", "pt"}, {kSafetensorsConfigKey, config.dump()}});
  } else {
    tmw_out.emplace(path, config, table);
  }
  for (size_t i = 0; i < state.size(); ++i) {
    auto host = state[i].second.detach().to(torch::kCPU).to(torch_dtype(table[i].dtype)).contiguous();
    const size_t bytes = size_t(host.numel()) * host.element_size();
    if (st_out) st_out->write_next(host.data_ptr(), bytes);
    else tmw_out->write_next(host.data_ptr(), bytes);
  }
  if (st_out) st_out->finish();
  else tmw_out->finish();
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
