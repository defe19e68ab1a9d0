// Completion's model-free half: the forced prefix, the join and the seam report.
#include "treemesh/token/completion.hpp"

#include <algorithm>
#include <unordered_map>
#include <unordered_set>

#include "treemesh/error.hpp"
#include "treemesh/mesh/edge_map.hpp"
#include "treemesh/mesh/quantize.hpp"

namespace treemesh {

namespace {

int64_t grid_key(const IVec3& q) { return int64_t(q[0]) | (int64_t(q[1]) << 21) | (int64_t(q[2]) << 42); }

IVec3 grid_of(const Vec3& v, int bits) {
  return {quantize_coord(v[0], bits), quantize_coord(v[1], bits), quantize_coord(v[2], bits)};
}

uint64_t corner_set_key(Face f) {
  std::sort(f.begin(), f.end());
  return (uint64_t(uint32_t(f[0])) << 42) ^ (uint64_t(uint32_t(f[1])) << 21) ^ uint64_t(uint32_t(f[2]));
}

}  // namespace

ForcedPrefix completion_prefix(const Mesh& partial, int bits, int64_t max_faces) {
  ForcedPrefix p;
  if (partial.F.empty()) fail("partial mesh: it has no faces");
  p.mesh = quantize_and_clean(partial, bits);
  if (p.mesh.F.empty()) fail("partial mesh: no faces are left on the {}-bit grid (all degenerate)", bits);
  if (max_faces > 0 && p.faces() > max_faces)
    fail("partial mesh: {} faces on the {}-bit grid, more than the model's limit of {}", p.faces(), bits, max_faces);
  try {
    p.sequence = to_training_sequence(to_decoder_sequence(encode_traversal(p.mesh)));
  } catch (const Error& e) {
    fail("partial mesh: {} (completion forces the partial's own tree sequence, so it must be tokenizable: "
         "manifold and consistently wound on the {}-bit grid)", e.what(), bits);
  }
  if (p.sequence.size() < 1 || p.sequence.targets.back() != kEos) fail("partial mesh: its sequence does not end in EOS");
  p.sequence.inputs.pop_back();  // generation decides what follows, EOS included
  p.sequence.targets.pop_back();
  // the grid vertex -> the first input vertex of its cell that a face uses
  std::unordered_map<int64_t, int32_t> first_input;
  for (const Face& f : partial.F)
    for (int32_t c : f)
      if (c >= 0 && size_t(c) < partial.V.size()) first_input.emplace(grid_key(grid_of(partial.V[c], bits)), c);
  p.input_vertex.resize(p.mesh.V.size(), -1);
  for (size_t i = 0; i < p.mesh.V.size(); ++i) {
    auto it = first_input.find(grid_key(p.mesh.V[i]));
    if (it == first_input.end()) fail("partial mesh: grid vertex {} has no input vertex (internal)", i);
    p.input_vertex[i] = it->second;
  }
  return p;
}

SeamReport seam_report(const Mesh& joined, size_t partial_faces) {
  SeamReport r;
  const EdgeMap em = build_edge_map(joined.F, int32_t(joined.V.size()));
  for (int32_t e = 0; e < em.num_edges(); ++e) {
    const int32_t n = em.count(e);
    if (n > 2) ++r.non_manifold;
    int32_t old_use = -1, new_use = -1, olds = 0, news = 0;
    for (int32_t i = 0; i < n; ++i) {
      const int32_t h = em.use(e, i);
      if (size_t(EdgeMap::face(h)) < partial_faces) ++olds, old_use = h;
      else ++news, new_use = h;
    }
    if (olds != 1) continue;  // not one of the partial's boundary edges
    ++r.open_edges;
    if (news == 0) ++r.still_open;
    else if (news == 1 && em.forward[old_use] != em.forward[new_use]) ++r.joined;
    else if (news == 1) ++r.misoriented;
  }
  return r;
}

JoinedMesh join_completion(const Mesh& partial, const ForcedPrefix& prefix, const QuantMesh& generated,
                           const std::function<Vec3(const Vec3&)>& to_input,
                           const std::function<bool(const std::array<Vec3, 3>&)>& keep_face) {
  JoinedMesh out;
  out.mesh = partial;
  out.kept_faces = int64_t(partial.F.size());
  const size_t nP = prefix.mesh.V.size();
  std::vector<int32_t> vertex_of(generated.V.size(), -1);  // generated vertex -> output vertex
  for (size_t i = 0; i < nP && i < generated.V.size(); ++i) vertex_of[i] = prefix.input_vertex[i];
  // the partial's own corner sets (in output ids), so that a regenerated copy is dropped
  std::unordered_set<uint64_t> seen;
  for (const Face& f : partial.F) seen.insert(corner_set_key(f));
  auto dequant = [&](int32_t v) {
    const IVec3& q = generated.V[size_t(v)];
    return Vec3{dequantize_coord(q[0], generated.bits), dequantize_coord(q[1], generated.bits),
                dequantize_coord(q[2], generated.bits)};
  };
  for (size_t k = size_t(prefix.faces()); k < generated.F.size(); ++k) {
    const Face& g = generated.F[k];
    bool bad = false;
    for (int32_t c : g) bad |= c < 0 || size_t(c) >= generated.V.size();
    if (bad || g[0] == g[1] || g[1] == g[2] || g[0] == g[2]) {
      ++out.dropped_faces;
      continue;
    }
    if (keep_face && !keep_face({dequant(g[0]), dequant(g[1]), dequant(g[2])})) {
      ++out.dropped_faces;
      continue;
    }
    // distinct generated ids map to distinct output ids (distinct grid cells), so only a face
    // of vertices that exist already can repeat an earlier one
    const bool all_mapped = vertex_of[size_t(g[0])] >= 0 && vertex_of[size_t(g[1])] >= 0 && vertex_of[size_t(g[2])] >= 0;
    if (all_mapped &&
        !seen.insert(corner_set_key({vertex_of[size_t(g[0])], vertex_of[size_t(g[1])], vertex_of[size_t(g[2])]})).second) {
      ++out.dropped_faces;
      continue;
    }
    Face f;
    for (int c = 0; c < 3; ++c) {
      int32_t& o = vertex_of[size_t(g[c])];
      if (o < 0) {
        o = int32_t(out.mesh.V.size());
        out.mesh.V.push_back(to_input(dequant(g[c])));
      }
      f[c] = o;
    }
    if (!all_mapped) seen.insert(corner_set_key(f));
    out.mesh.F.push_back(f);
    ++out.new_faces;
  }
  out.seam = seam_report(out.mesh, partial.F.size());
  return out;
}

}  // namespace treemesh
