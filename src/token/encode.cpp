// Tree sequencing (spec section 2), written to give the reference's exact order.
#include <algorithm>

#include "treemesh/error.hpp"
#include "treemesh/mesh/halfedge.hpp"
#include "treemesh/token/tree_sequence.hpp"

namespace treemesh {

int64_t Traversal::size() const {
  int64_t n = 0;
  for (auto& c : components) n += static_cast<int64_t>(c.targets.size());
  return n;
}

int64_t Traversal::num_faces() const {
  int64_t n = 0;
  for (auto& c : components)
    for (int32_t t : c.targets) n += t >= 0;
  return n;
}

Traversal encode_traversal(const QuantMesh& m) {
  HalfEdgeMesh he;
  if (auto issue = build_halfedges(m, he)) fail("mesh is not tokenizable: {}", issue->message);
  const int32_t nh = he.size();
  // added: the half-edge's face has been emitted (or the half-edge was pushed). Global.
  // visited_in[h] == component id: visited in that component. removed: out of the start pool.
  std::vector<char> added(nh, 0), removed(nh, 0);
  std::vector<int32_t> visited_in(nh, -1);
  std::vector<int32_t> stack, visited_list;
  stack.reserve(64);
  Traversal out;
  int32_t next_start = 0;
  for (int32_t comp = 0;; ++comp) {
    while (next_start < nh && removed[next_start]) ++next_start;
    if (next_start >= nh) break;
    ComponentTraversal ct;
    visited_list.clear();
    auto visit = [&](int32_t h) {
      if (visited_in[h] != comp) {
        visited_in[h] = comp;
        visited_list.push_back(h);
      }
    };
    const int32_t h0 = next_start;
    const EdgeIn first{he.tail[h0], he.head[h0]};
    const int32_t r = HalfEdgeMesh::next(h0), l = HalfEdgeMesh::next(r);
    ct.inputs.push_back(first);
    ct.targets.push_back(he.head[r]);
    for (int32_t h : {h0, l, r}) {
      stack.push_back(h);
      added[h] = 1;
    }
    while (!stack.empty()) {
      const int32_t h = stack.back();
      stack.pop_back();
      const EdgeIn input{he.head[h], he.tail[h]};
      ct.inputs.push_back(input);
      if (input == first) {
        ct.targets.push_back(kStop);
        visit(h);
        continue;
      }
      if (visited_in[h] == comp) {
        ct.targets.push_back(kStop);
        continue;
      }
      visit(h);
      const int32_t t = he.twin[h];
      if (t < 0) {
        ct.targets.push_back(kStop);
        continue;
      }
      added[t] = 1;
      visit(t);
      const int32_t rt = HalfEdgeMesh::next(t), lt = HalfEdgeMesh::next(rt);
      if (added[lt] && added[rt]) {
        ct.targets.push_back(kStop);
        continue;
      }
      ct.targets.push_back(he.head[rt]);
      if (!added[lt]) stack.push_back(lt), added[lt] = 1;
      if (!added[rt]) stack.push_back(rt), added[rt] = 1;
    }
    for (int32_t h : visited_list) removed[h] = 1;
    out.components.push_back(std::move(ct));
  }
  return out;
}

DecoderSequence to_decoder_sequence(const Traversal& t) {
  DecoderSequence s;
  const size_t n = static_cast<size_t>(t.size() + 2 * static_cast<int64_t>(t.components.size()) + 1);
  s.inputs.reserve(n);
  s.targets.reserve(n);
  for (auto& c : t.components) {
    if (c.inputs.empty()) continue;
    const EdgeIn ab = c.inputs[0];
    s.inputs.push_back({kNoVertex, kNoVertex});
    s.targets.push_back(ab[0]);
    s.inputs.push_back({ab[0], kNoVertex});
    s.targets.push_back(ab[1]);
    s.inputs.insert(s.inputs.end(), c.inputs.begin(), c.inputs.end());
    s.targets.insert(s.targets.end(), c.targets.begin(), c.targets.end());
  }
  s.inputs.push_back({kNoVertex, kNoVertex});
  s.targets.push_back(kEos);
  return s;
}

DecoderSequence to_training_sequence(const DecoderSequence& s) {
  int64_t last = -1;
  for (int64_t i = s.size() - 1; i >= 0; --i)
    if (s.targets[i] >= 0) {
      last = i;
      break;
    }
  DecoderSequence out;
  if (last < 0 || last + 1 >= s.size()) return out;  // nothing to learn from
  out.inputs.assign(s.inputs.begin(), s.inputs.begin() + last + 2);
  out.targets.assign(s.targets.begin(), s.targets.begin() + last + 2);
  out.targets.back() = kEos;
  return out;
}

std::vector<int32_t> naive_tokens(const QuantMesh& m) {
  // Each face rotated so its lowest vertex (in the (z, y, x) order) comes first, keeping its
  // winding; faces sorted lexicographically; 9 coordinate tokens (z, y, x per corner).
  std::vector<Face> faces = m.F;
  for (Face& f : faces) {
    int r = 0;
    if (f[1] < f[r]) r = 1;
    if (f[2] < f[r]) r = 2;
    f = {f[r], f[(r + 1) % 3], f[(r + 2) % 3]};
  }
  std::sort(faces.begin(), faces.end());
  std::vector<int32_t> tokens;
  tokens.reserve(faces.size() * 9);
  for (const Face& f : faces)
    for (int32_t c : f) {
      const IVec3& p = m.V[c];
      tokens.insert(tokens.end(), {p[2], p[1], p[0]});
    }
  return tokens;
}

}  // namespace treemesh
