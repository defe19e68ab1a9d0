// Synthetic families: drawing, placement, checks and the training source (synth.hpp).
#include "treemesh/data/synth.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>

#include "synth_shapes.hpp"
#include "treemesh/error.hpp"
#include "treemesh/eval/mesh_stats.hpp"
#include "treemesh/mesh/orient.hpp"
#include "treemesh/mesh/quantize.hpp"
#include "treemesh/token/tree_sequence.hpp"
#include "treemesh/util/union_find.hpp"

namespace treemesh {
namespace {

struct FamilyEntry {
  SynthFamily family;
  const char* name;
  Mesh (*build)(synth::Rng&);  // null for Scene
};

const FamilyEntry kFamilies[] = {
    {SynthFamily::Box, "box", synth::box},
    {SynthFamily::BevelBox, "bevel-box", synth::bevel_box},
    {SynthFamily::Prism, "prism", synth::prism},
    {SynthFamily::Antiprism, "antiprism", synth::antiprism},
    {SynthFamily::Cylinder, "cylinder", synth::cylinder},
    {SynthFamily::Pyramid, "pyramid", synth::pyramid},
    {SynthFamily::Cone, "cone", synth::cone},
    {SynthFamily::Frustum, "frustum", synth::frustum},
    {SynthFamily::UvSphere, "uv-sphere", synth::uv_sphere},
    {SynthFamily::IcoSphere, "ico-sphere", synth::ico_sphere},
    {SynthFamily::Capsule, "capsule", synth::capsule},
    {SynthFamily::Torus, "torus", synth::torus},
    {SynthFamily::HexNut, "hex-nut", synth::hex_nut},
    {SynthFamily::Washer, "washer", synth::washer},
    {SynthFamily::Stairs, "stairs", synth::stairs},
    {SynthFamily::LBeam, "l-beam", synth::l_beam},
    {SynthFamily::TBeam, "t-beam", synth::t_beam},
    {SynthFamily::UChannel, "u-channel", synth::u_channel},
    {SynthFamily::Voxels, "voxels", synth::voxels},
    {SynthFamily::Scene, "scene", nullptr},
};

const FamilyEntry& entry(SynthFamily f) {
  for (const auto& e : kFamilies)
    if (e.family == f) return e;
  fail("synth: unknown family {}", int(f));
}

Vec3 bbox_size(const Mesh& m, Vec3* lo_out = nullptr) {
  Vec3 lo{1e300, 1e300, 1e300}, hi{-1e300, -1e300, -1e300};
  for (const Vec3& v : m.V)
    for (int k = 0; k < 3; ++k) lo[k] = std::min(lo[k], v[k]), hi[k] = std::max(hi[k], v[k]);
  if (lo_out) *lo_out = lo;
  return {hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2]};
}

// Non-uniform scale, then a turn about z (and sometimes a tilt about x), then a shift.
void place(Mesh& m, synth::Rng& rng) {
  double s[3];
  for (double& v : s) v = synth::uniform(rng, 0.6, 1.4);
  const double yaw = synth::uniform(rng, 0, 2 * std::numbers::pi);
  const double tilt = synth::coin(rng, 0.25) ? synth::uniform(rng, -std::numbers::pi / 2, std::numbers::pi / 2) : 0.0;
  const Vec3 shift{synth::uniform(rng, -2, 2), synth::uniform(rng, -2, 2), synth::uniform(rng, -2, 2)};
  const double cy = std::cos(yaw), sy = std::sin(yaw), ct = std::cos(tilt), st = std::sin(tilt);
  for (Vec3& v : m.V) {
    double x = v[0] * s[0], y = v[1] * s[1], z = v[2] * s[2];
    const double y1 = ct * y - st * z, z1 = st * y + ct * z;  // tilt about x
    v = {cy * x - sy * y1 + shift[0], sy * x + cy * y1 + shift[1], z1 + shift[2]};
  }
}

void append(Mesh& dst, const Mesh& src) {
  const int32_t base = int32_t(dst.V.size());
  dst.V.insert(dst.V.end(), src.V.begin(), src.V.end());
  for (Face f : src.F) dst.F.push_back({f[0] + base, f[1] + base, f[2] + base});
}

// Families a scene's parts are drawn from (no scenes, no voxels: parts stay simple).
const SynthFamily kSceneParts[] = {SynthFamily::Box, SynthFamily::BevelBox, SynthFamily::Prism, SynthFamily::Cylinder,
                                   SynthFamily::Pyramid, SynthFamily::Cone, SynthFamily::Frustum, SynthFamily::UvSphere,
                                   SynthFamily::Capsule, SynthFamily::Torus, SynthFamily::Washer, SynthFamily::LBeam};

// 2..4 parts, each oriented on its own, sized 0.5..1 and set in the cells of a 2 x 2 layout
// with gaps, at random heights and offsets.
Mesh scene(synth::Rng& rng) {
  const int parts = synth::randint(rng, 2, 4);
  Mesh out;
  for (int p = 0; p < parts; ++p) {
    const SynthFamily f = kSceneParts[synth::randint(rng, 0, int(std::size(kSceneParts)) - 1)];
    Mesh m = entry(f).build(rng);
    fix_normals(m);
    Vec3 lo;
    const Vec3 size = bbox_size(m, &lo);
    const double scale = synth::uniform(rng, 0.5, 1.0) / std::max({size[0], size[1], size[2]});
    const double x = 1.2 * (p % 2) + synth::uniform(rng, 0, 0.1), y = 1.2 * (p / 2) + synth::uniform(rng, 0, 0.1);
    const double z = synth::uniform(rng, 0, 0.3);
    for (Vec3& v : m.V) v = {x + (v[0] - lo[0]) * scale, y + (v[1] - lo[1]) * scale, z + (v[2] - lo[2]) * scale};
    append(out, m);
  }
  return out;
}

Mesh draw(SynthFamily family, synth::Rng& rng) {
  Mesh m;
  if (family == SynthFamily::Scene) {
    m = scene(rng);
  } else {
    m = entry(family).build(rng);
    if (!m.F.empty()) fix_normals(m);
  }
  if (m.F.empty()) return m;
  place(m, rng);  // a scene's parts were oriented one by one: fix_normals sees one volume
  return m;
}

}  // namespace

const std::vector<SynthFamily>& synth_families() {
  static const std::vector<SynthFamily> all = [] {
    std::vector<SynthFamily> v;
    for (const auto& e : kFamilies) v.push_back(e.family);
    return v;
  }();
  return all;
}

std::string synth_family_name(SynthFamily f) { return entry(f).name; }

std::vector<SynthFamily> parse_synth_families(const std::string& list) {
  if (list == "all") return synth_families();
  std::vector<SynthFamily> out;
  size_t a = 0;
  while (a <= list.size()) {
    size_t b = list.find(',', a);
    if (b == std::string::npos) b = list.size();
    const std::string name = list.substr(a, b - a);
    a = b + 1;
    if (name.empty()) continue;
    bool found = false;
    for (const auto& e : kFamilies)
      if (name == e.name) {
        if (std::find(out.begin(), out.end(), e.family) == out.end()) out.push_back(e.family);
        found = true;
      }
    if (!found) {
      std::string known;
      for (const auto& e : kFamilies) known += (known.empty() ? "" : ", ") + std::string(e.name);
      fail("synth: unknown family '{}' (known: all, {})", name, known);
    }
  }
  if (out.empty()) fail("synth: no family named in '{}'", list);
  return out;
}

std::string synth_check(const Mesh& m) {
  if (m.F.empty()) return "no faces";
  if (int64_t(m.F.size()) > kSynthMaxFaces) return fmt::format("{} faces (limit {})", m.F.size(), kSynthMaxFaces);
  const eval::MeshStats st = eval::compute_mesh_stats(m);
  if (st.vertices != int64_t(m.V.size())) return "vertices at the same position";
  if (!st.watertight || !st.oriented) return st.manifold ? "not closed or not consistently wound" : "not manifold";
  if (st.degenerate_faces) return "degenerate faces";
  // Every part (vertex-connected component) must enclose a positive volume.
  UnionFind uf(m.V.size());
  for (const Face& f : m.F) uf.unite(f[0], f[1]), uf.unite(f[1], f[2]);
  std::vector<double> volume(m.V.size(), 0.0);
  for (const Face& f : m.F) {
    const Vec3 &a = m.V[size_t(f[0])], &b = m.V[size_t(f[1])], &c = m.V[size_t(f[2])];
    volume[size_t(uf.find(f[0]))] += (a[0] * (b[1] * c[2] - b[2] * c[1]) - a[1] * (b[0] * c[2] - b[2] * c[0]) +
                                      a[2] * (b[0] * c[1] - b[1] * c[0])) / 6;
  }
  for (size_t i = 0; i < volume.size(); ++i)
    if (uf.find(int32_t(i)) == int32_t(i) && volume[i] <= 0) return "a part is wound inward";
  // Clean at 7 bits: the normalized, quantized copy keeps every vertex and face and stays
  // closed and manifold, and the tokenizer accepts it.
  Mesh n = m;
  normalize(n);
  const QuantMesh q = quantize_and_clean(n, 7);
  if (q.V.size() != m.V.size() || q.F.size() != m.F.size()) return "7-bit quantization merges vertices or faces";
  const eval::MeshStats qs = eval::compute_mesh_stats(dequantize(q));
  if (!qs.watertight || !qs.oriented || qs.degenerate_faces) return "not closed and manifold at 7 bits";
  try {
    (void)encode_traversal(q);
  } catch (const Error& e) {
    return std::string("not tokenizable: ") + e.what();
  }
  return "";
}

Mesh synth_mesh(SynthFamily family, uint64_t seed, SynthInfo* info) {
  std::string last;
  for (int attempt = 1; attempt <= 64; ++attempt) {
    synth::Rng rng(mix_seed({0x5e17ull, uint64_t(family), seed, uint64_t(attempt)}));
    Mesh m = draw(family, rng);
    last = synth_check(m);
    if (last.empty()) {
      if (info) {
        info->attempts = attempt;
        info->parts = int(eval::compute_mesh_stats(m).components);
      }
      return m;
    }
  }
  fail("synth: {} seed {}: 64 draws failed the checks (last: {})", synth_family_name(family), seed, last);
}

namespace {
class SynthSource final : public MeshSource {
 public:
  SynthSource(std::vector<SynthFamily> families, uint64_t first, int64_t count)
      : families_(std::move(families)), first_(first), count_(count) {}
  int64_t size() const override { return count_; }
  Mesh load(int64_t i) const override { return synth_mesh(family(i), seed(i)); }
  std::string name(int64_t i) const override { return fmt::format("synth:{}:{}", synth_family_name(family(i)), seed(i)); }
  int64_t length_hint(int64_t) const override { return 0; }

 private:
  SynthFamily family(int64_t i) const { return families_[size_t(i % int64_t(families_.size()))]; }
  uint64_t seed(int64_t i) const { return first_ + uint64_t(i / int64_t(families_.size())); }
  std::vector<SynthFamily> families_;
  uint64_t first_;
  int64_t count_;
};
}  // namespace

std::unique_ptr<MeshSource> make_synth_source(std::vector<SynthFamily> families, uint64_t first_seed, int64_t count) {
  if (families.empty()) fail("synth: no families");
  if (count <= 0) fail("synth: {} items (must be positive)", count);
  const uint64_t last = first_seed + uint64_t((count - 1) / int64_t(families.size()));
  if (!synth_seed_is_held_out(first_seed) && synth_seed_is_held_out(last))
    fail("synth: training seeds {}..{} reach the held-out range (from {})", first_seed, last, kSynthHeldOutSeed);
  return std::make_unique<SynthSource>(std::move(families), first_seed, count);
}

}  // namespace treemesh
