// On-the-fly preparation of training samples.
#include "treemesh/data/training_sample.hpp"

#include "treemesh/error.hpp"
#include "treemesh/mesh/io.hpp"
#include "treemesh/mesh/quantize.hpp"
#include "treemesh/mesh/sampling.hpp"

namespace treemesh {

uint64_t mix_seed(std::initializer_list<uint64_t> parts) {
  uint64_t h = 0x9e3779b97f4a7c15ull;
  for (uint64_t p : parts) {
    h ^= p + 0x9e3779b97f4a7c15ull + (h << 6) + (h >> 2);
    uint64_t z = (h += 0x9e3779b97f4a7c15ull);
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ull;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebull;
    h = z ^ (z >> 31);
  }
  return h;
}

namespace {

class FileSource final : public MeshSource {
 public:
  explicit FileSource(const std::vector<std::string>& paths) : paths_(paths) {
    for (auto& p : paths) meshes_.push_back(read_mesh(p));
  }
  int64_t size() const override { return int64_t(meshes_.size()); }
  Mesh load(int64_t i) const override { return meshes_.at(size_t(i)); }
  std::string name(int64_t i) const override { return paths_.at(size_t(i)); }
  int64_t length_hint(int64_t i) const override { return 2 * int64_t(meshes_.at(size_t(i)).F.size()); }

 private:
  std::vector<std::string> paths_;
  std::vector<Mesh> meshes_;
};

class ConcatSource final : public MeshSource {
 public:
  ConcatSource(const MeshSource& a, const MeshSource& b) : a_(a), b_(b) {}
  int64_t size() const override { return a_.size() + b_.size(); }
  Mesh load(int64_t i) const override { return i < a_.size() ? a_.load(i) : b_.load(i - a_.size()); }
  std::string name(int64_t i) const override { return i < a_.size() ? a_.name(i) : b_.name(i - a_.size()); }
  int64_t length_hint(int64_t i) const override {
    return i < a_.size() ? a_.length_hint(i) : b_.length_hint(i - a_.size());
  }

 private:
  const MeshSource &a_, &b_;
};

// Quantize, clean and tokenize; false when the mesh is not usable. [O(V log V + F log F)]
bool tokenize(const Mesh& normalized, const SampleOptions& opt, PreparedSample& out, std::string* why) {
  QuantMesh q;
  try {
    q = quantize_and_clean(normalized, opt.bits);
    if (q.F.empty()) {
      if (why) *why = "no faces left after cleaning";
      return false;
    }
    if (int64_t(q.F.size()) > opt.max_faces) {
      if (why) *why = fmt::format("{} faces after cleaning (limit {})", q.F.size(), opt.max_faces);
      return false;
    }
    out.sequence = to_training_sequence(to_decoder_sequence(encode_traversal(q)));
  } catch (const Error& e) {
    if (why) *why = e.what();
    return false;
  }
  out.vertices = std::move(q.V);
  out.faces = int64_t(q.F.size());
  return true;
}

}  // namespace

std::unique_ptr<MeshSource> make_file_source(const std::vector<std::string>& paths) {
  return std::make_unique<FileSource>(paths);
}

std::unique_ptr<MeshSource> make_concat_source(const MeshSource& a, const MeshSource& b) {
  return std::make_unique<ConcatSource>(a, b);
}

PreparedSample prepare_sample(const Mesh& mesh, const SampleOptions& opt, uint64_t seed) {
  std::mt19937_64 rng(seed);
  PreparedSample out;
  Mesh used;
  bool ok = false;
  if (opt.augment) {
    for (int attempt = 1; attempt <= opt.max_attempts && !ok; ++attempt) {
      used = mesh;
      apply_augmentation(used, draw_augmentation(opt.augmentation, rng));
      ok = tokenize(used, opt, out, nullptr);
      out.attempts = attempt;
      out.augmented = ok;
    }
  }
  if (!ok) {  // the plain mesh: center, scale, 0.97, clip, no random draw
    used = mesh;
    apply_augmentation(used, AugmentDraw{});
    std::string why;
    if (!tokenize(used, opt, out, &why)) fail("sample cannot be used: {}", why);
  }
  std::uniform_real_distribution<double> U(0.0, 1.0);
  auto pts = sample_surface_points(used, opt.points, rng());
  if (U(rng) < opt.noise_probability) add_gaussian_noise(pts, opt.noise_sigma_max * U(rng), rng());
  out.points.resize(pts.size());
  for (size_t i = 0; i < pts.size(); ++i)
    for (int k = 0; k < 3; ++k) out.points[i][k] = float(pts[i][k]);
  return out;
}

}  // namespace treemesh
