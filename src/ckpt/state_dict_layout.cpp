// The layout check, the stored-dtype rule and the PointEmbed basis check.
#include "treemesh/ckpt/state_dict_layout.hpp"

#include <cmath>
#include <unordered_map>

#include "treemesh/error.hpp"
#include "treemesh/util/dtype.hpp"

namespace treemesh {

std::string LayoutCheck::message() const {
  if (ok()) return "ok";
  std::vector<std::string> parts;
  // The first few names of each kind: a file of a wholly different model would otherwise
  // make a message of tens of kilobytes (the full lists are in the LayoutCheck).
  auto list = [](const std::vector<std::string>& names) {
    constexpr size_t kShown = 8;
    std::string s;
    for (size_t i = 0; i < names.size() && i < kShown; ++i) s += (s.empty() ? "" : ", ") + names[i];
    if (names.size() > kShown) s += fmt::format(", ... {} more", names.size() - kShown);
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

void require_state_dict(const std::vector<NamedShape>& actual, const ModelConfig& c, const std::string& what) {
  const LayoutCheck r = check_state_dict(actual, expected_state_dict(c));
  if (!r.ok()) fail("{}: state dict does not match {}: {}", what, describe(c), r.message());
}

DType stored_dtype(const std::string& name, DType source, DType requested) {
  if (!dtype_is_floating(source) || !dtype_is_floating(requested)) return source;
  if (name == kPointEmbedBasisKey) return DType::Float32;
  return requested;
}

void check_point_embed_basis(const std::vector<float>& stored, DType stored_as, const std::string& where) {
  const std::vector<float> exact = point_embed_basis();
  if (stored.size() != exact.size())
    fail("{}: {} has {} values, the fixed basis has {}", where, kPointEmbedBasisKey, stored.size(), exact.size());
  // round to nearest: relative error at most half an ulp of the stored type
  const double rel = stored_as == DType::BFloat16 ? 1.0 / 256 : stored_as == DType::Float16 ? 1.0 / 2048 : 1e-6;
  const int64_t cols = kPointEmbedFeatures / 2;
  for (size_t i = 0; i < exact.size(); ++i)
    if (!(std::fabs(double(stored[i]) - double(exact[i])) <= rel * std::fabs(double(exact[i]))))
      fail("{}: {} [{}, {}] is {}, the fixed basis has {}: not a TreeMeshGPT PointEmbed", where, kPointEmbedBasisKey,
           int64_t(i) / cols, int64_t(i) % cols, stored[i], exact[i]);
}

}  // namespace treemesh
