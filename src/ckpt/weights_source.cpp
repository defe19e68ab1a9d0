// WeightsSource: format detection and a common tensor list over TorchCheckpoint /
// WeightsFile / SafetensorsFile.
#include "treemesh/ckpt/weights_source.hpp"

#include <fcntl.h>
#include <unistd.h>

#include <sys/stat.h>

#include <cerrno>
#include <cmath>
#include <cstring>
#include <optional>
#include <unordered_map>

#include "treemesh/error.hpp"
#include "treemesh/ckpt/int8_weights.hpp"
#include "treemesh/ckpt/safetensors_file.hpp"
#include "treemesh/ckpt/torch_checkpoint.hpp"
#include "treemesh/util/json_limits.hpp"
#include "treemesh/util/printable.hpp"
#include "treemesh/ckpt/weights_file.hpp"

namespace treemesh {

struct WeightsSource::Impl {
  std::string path;
  std::optional<TorchCheckpoint> pt;
  std::optional<WeightsFile> tmw;
  std::optional<SafetensorsFile> st;
  nlohmann::json st_config = nlohmann::json::object();  // parsed __metadata__ treemesh_config
  std::vector<SourceTensor> tensors;
  std::unordered_map<std::string, size_t> by_name;
  std::unordered_map<std::string, SourceTensor> int8_scales;  // int8 weight name -> its scale
  nlohmann::json empty_config = nlohmann::json::object();
};

namespace {
// An int8 weight NAME [out, in] and NAME_scale float32 [out] (int8_weights.hpp) become one
// entry: NAME, int8, with its scale kept aside; a scale of the wrong dtype or shape is an
// error. A _scale without an int8 partner stays a tensor (the layout check names it).
void pair_int8_scales(const std::string& path, std::vector<SourceTensor>& tensors,
                      std::unordered_map<std::string, SourceTensor>& scales) {
  std::unordered_map<std::string, const SourceTensor*> all;
  for (const auto& t : tensors) all.emplace(t.name, &t);
  std::unordered_map<std::string, bool> is_scale;
  for (const auto& t : tensors) {
    if (t.dtype != DType::Int8) continue;
    auto it = all.find(int8_scale_name(t.name));
    if (it == all.end()) continue;  // a bare int8 tensor: no loader converts it
    const SourceTensor& sc = *it->second;
    if (t.shape.size() != 2 || sc.dtype != DType::Float32 || sc.shape != std::vector<int64_t>{t.shape[0]})
      fail("{}: '{}' (the scale of int8 weights '{}' {}) is {} {}, expected float32 [{}]", path, sc.name, t.name,
           shape_string(t.shape), dtype_name(sc.dtype), shape_string(sc.shape), t.shape.size() == 2 ? t.shape[0] : 0);
    scales.emplace(t.name, sc);
    is_scale[sc.name] = true;
  }
  if (is_scale.empty()) return;
  std::vector<SourceTensor> kept;
  for (auto& t : tensors)
    if (!is_scale.count(t.name)) kept.push_back(std::move(t));
  tensors = std::move(kept);
}
}  // namespace

WeightsSource::WeightsSource() = default;
WeightsSource::WeightsSource(WeightsSource&&) noexcept = default;
WeightsSource& WeightsSource::operator=(WeightsSource&&) noexcept = default;
WeightsSource::~WeightsSource() = default;

WeightsSource WeightsSource::open(const std::string& path) {
  auto impl = std::make_unique<Impl>();
  impl->path = path;
  unsigned char head[9] = {0};
  ssize_t got = 0;
  {
    // O_NONBLOCK and a regular file only: a FIFO would block the open, /dev/zero never end
    int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC | O_NONBLOCK);
    if (fd < 0) fail("{}: cannot open: {}", path, std::strerror(errno));
    struct stat st {};
    if (::fstat(fd, &st) != 0 || !S_ISREG(st.st_mode)) {
      ::close(fd);
      fail("{}: not a regular file ({})", path, S_ISDIR(st.st_mode) ? "a folder" : S_ISFIFO(st.st_mode) ? "a FIFO" : "a device or socket");
    }
    got = ::pread(fd, head, sizeof head, 0);
    ::close(fd);
    if (got < 4) fail("{}: not a weights file (only {} bytes)", path, got < 0 ? 0 : got);
  }
  if (std::memcmp(head, "TMW1", 4) == 0) {
    impl->tmw.emplace(WeightsFile::open(path));
    for (const auto& t : impl->tmw->tensors()) impl->tensors.push_back({t.name, t.dtype, t.shape});
  } else if (std::memcmp(head, "PK", 2) == 0) {
    impl->pt.emplace(TorchCheckpoint::open(path, "model"));
    for (const auto& t : impl->pt->tensors()) impl->tensors.push_back({t.name, t.dtype, t.shape});
  } else if (looks_like_safetensors(head, size_t(got))) {
    impl->st.emplace(SafetensorsFile::open(path));
    for (const auto& t : impl->st->tensors()) impl->tensors.push_back({t.name, t.dtype, t.shape});
    const auto& meta = impl->st->metadata();
    if (auto it = meta.find(kSafetensorsConfigKey); it != meta.end()) {
      impl->st_config = parse_untrusted_json(it->second, path + ": __metadata__ " + kSafetensorsConfigKey);
      if (!impl->st_config.is_object())
        fail("{}: __metadata__ {} is a JSON {}, not an object", path, kSafetensorsConfigKey, impl->st_config.type_name());
    }
  } else {
    fail("{}: not a weights file (neither a .tmw, a PyTorch zip checkpoint nor safetensors)", path);
  }
  pair_int8_scales(path, impl->tensors, impl->int8_scales);
  for (size_t i = 0; i < impl->tensors.size(); ++i) impl->by_name.emplace(impl->tensors[i].name, i);
  WeightsSource s;
  s.impl_ = std::move(impl);
  // Every scale finite and >= 0, read once here (one float per row): a NaN scale turns its
  // whole row into NaN and a negative one flips it, and nothing downstream would notice.
  for (const auto& [name, sc] : s.impl_->int8_scales) {
    std::vector<float> v(static_cast<size_t>(sc.numel()));
    s.read(sc, v.data(), v.size() * sizeof(float));
    for (size_t r = 0; r < v.size(); ++r)
      if (!std::isfinite(v[r]) || v[r] < 0)
        fail("{}: '{}' (the scale of int8 weights '{}') is {} at row {}: a scale must be finite and >= 0", path,
             printable(sc.name, 200), printable(name, 200), v[r], r);
  }
  return s;
}

WeightsFormat WeightsSource::format() const {
  return impl_->tmw ? WeightsFormat::Tmw : impl_->st ? WeightsFormat::Safetensors : WeightsFormat::Torch;
}
const char* WeightsSource::format_name() const {
  return impl_->tmw ? "treemesh-tmw" : impl_->st ? "safetensors" : "pytorch-zip";
}
const std::string& WeightsSource::path() const { return impl_->path; }
const std::vector<SourceTensor>& WeightsSource::tensors() const { return impl_->tensors; }
void WeightsSource::set_verify_checksums(bool on) {
  if (impl_->pt) impl_->pt->set_verify_crc(on);
  if (impl_->tmw) impl_->tmw->set_verify_crc(on);
}

const TorchCheckpoint* WeightsSource::torch_checkpoint() const { return impl_->pt ? &*impl_->pt : nullptr; }
const WeightsFile* WeightsSource::weights_file() const { return impl_->tmw ? &*impl_->tmw : nullptr; }
const SafetensorsFile* WeightsSource::safetensors_file() const { return impl_->st ? &*impl_->st : nullptr; }
const nlohmann::json& WeightsSource::config() const {
  return impl_->tmw ? impl_->tmw->config() : impl_->st ? impl_->st_config : impl_->empty_config;
}

const SourceTensor* WeightsSource::find(const std::string& name) const {
  auto it = impl_->by_name.find(name);
  return it == impl_->by_name.end() ? nullptr : &impl_->tensors[it->second];
}

const SourceTensor* WeightsSource::int8_scale(const SourceTensor& t) const {
  auto it = impl_->int8_scales.find(t.name);
  return it == impl_->int8_scales.end() ? nullptr : &it->second;
}
bool WeightsSource::has_int8_weights() const { return !impl_->int8_scales.empty(); }

std::vector<NamedShape> WeightsSource::named_shapes() const {
  std::vector<NamedShape> out;
  for (const auto& t : impl_->tensors) out.push_back({t.name, t.shape, t.name == kPointEmbedBasisKey});
  return out;
}

ModelConfig WeightsSource::model_config() const {
  const nlohmann::json& j = config();
  if ((impl_->tmw || impl_->st) && j.contains("model_config"))
    return config_from_json(j.at("model_config").dump(), impl_->path);
  int64_t heads_hint = 0;
  if (impl_->tmw && j.contains("state_dict_config") && j["state_dict_config"].is_object()) {
    const auto& h = j["state_dict_config"].value("heads", nlohmann::json());
    if (h.is_number_integer() && h.get<int64_t>() > 0) heads_hint = h.get<int64_t>();
  }
  try {
    ModelConfig c = infer_model_config(named_shapes(), heads_hint);
    // A PyTorch state dict (or a safetensors file without treemesh's config, e.g. the
    // reference's weights re-saved for the hub) is taken to be the reference's, trained on
    // Y-up Objaverse meshes; treemesh's own models carry their config (Z up unless it says
    // otherwise).
    if (!impl_->tmw) c.up = UpAxis::Y;
    return c;
  } catch (const Error& e) {
    fail("{}: {}", impl_->path, e.what());
  }
}

void WeightsSource::check_point_embed_basis() const {
  const SourceTensor* t = find(kPointEmbedBasisKey);
  if (!t || !dtype_is_floating(t->dtype) || t->numel() != 3 * kPointEmbedFeatures / 2) return;
  std::vector<float> v(size_t(t->numel()));
  read_as(*t, DType::Float32, v.data(), v.size() * sizeof(float));
  treemesh::check_point_embed_basis(v, t->dtype, impl_->path);
}

void WeightsSource::read(const SourceTensor& t, void* dst, size_t bytes) const {
  if (impl_->tmw) {
    const WeightsTensor* w = impl_->tmw->find(t.name);
    if (!w) fail("{}: no tensor '{}'", impl_->path, t.name);
    impl_->tmw->read_tensor(*w, dst, bytes);
  } else if (impl_->st) {
    const SafetensorsTensor* w = impl_->st->find(t.name);
    if (!w) fail("{}: no tensor '{}'", impl_->path, t.name);
    impl_->st->read_tensor(*w, dst, bytes);
  } else {
    const TensorRecord* r = impl_->pt->find(t.name);
    if (!r) fail("{}: no tensor '{}'", impl_->path, t.name);
    impl_->pt->read_tensor(*r, dst, bytes);
  }
}

void WeightsSource::read_as(const SourceTensor& t, DType to, void* dst, size_t bytes) const {
  const size_t n = static_cast<size_t>(t.numel());
  if (bytes != n * static_cast<size_t>(dtype_size(to)))
    fail("{}: tensor '{}' as {} needs {} bytes, destination has {}", impl_->path, t.name, dtype_name(to),
         n * static_cast<size_t>(dtype_size(to)), bytes);
  if (to == t.dtype) {
    read(t, dst, bytes);
    return;
  }
  if (const SourceTensor* sc = int8_scale(t); sc && dtype_is_floating(to)) {
    std::vector<int8_t> q(n);
    std::vector<float> scale(static_cast<size_t>(sc->numel()));
    read(t, q.data(), q.size());
    read(*sc, scale.data(), scale.size() * sizeof(float));
    dequantize_rows_int8(q.data(), scale.data(), t.shape[0], t.shape[1], to, dst);
    return;
  }
  if (t.dtype == DType::Int8 && dtype_is_floating(to))
    fail("{}: int8 weights '{}' have no scale tensor '{}' (float32 [{}]): not an int8 weights file treemesh wrote",
         impl_->path, printable(t.name, 200), printable(int8_scale_name(t.name), 200), t.shape.empty() ? 0 : t.shape[0]);
  if (!dtype_is_floating(t.dtype) || !dtype_is_floating(to))
    fail("{}: tensor '{}' is {}, cannot load it as {}", impl_->path, t.name, dtype_name(t.dtype), dtype_name(to));
  std::vector<unsigned char> tmp(t.bytes());
  read(t, tmp.data(), tmp.size());
  convert_floats(t.dtype, tmp.data(), to, dst, n);
}

ReferenceLayoutCheck check_reference_layout(const WeightsSource& src) {
  ReferenceLayoutCheck r;
  try {
    r.config = src.model_config();
    r.has_config = true;
    r.config_stored = src.format() != WeightsFormat::Torch && src.config().contains("model_config");
    const LayoutCheck check = check_state_dict(src.named_shapes(), expected_state_dict(r.config));
    if (check.ok()) src.check_point_embed_basis();
    r.ok = check.ok();
    r.verdict = r.ok ? fmt::format("matches the reference layout ({} keys)", src.tensors().size()) : check.message();
  } catch (const Error& e) {
    r.ok = false;
    r.verdict = e.what();
  }
  return r;
}

void read_every_tensor(const WeightsSource& src) {
  std::vector<unsigned char> buf;
  auto read_one = [&](const SourceTensor& t) {
    buf.resize(t.bytes());
    src.read(t, buf.data(), buf.size());
  };
  for (const SourceTensor& t : src.tensors()) {
    read_one(t);
    if (const SourceTensor* sc = src.int8_scale(t)) read_one(*sc);
  }
}

}  // namespace treemesh
