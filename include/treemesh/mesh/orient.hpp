#pragma once
// Face orientation repair. Generated meshes: the reference ends generation with trimesh's
// fix_normals(), which makes the winding consistent across every edge two faces share and
// then inverts the mesh when its signed volume is negative; treemesh does the same. Dataset
// meshes: game meshes often have a few faces wound the other way; the dataset build flips
// them only when the fix is unambiguous. Both are one search with two policies.
#include <cstdint>
#include <vector>

#include "treemesh/mesh/mesh.hpp"

namespace treemesh {

// What fix_winding does at edges of three or more faces and at patches that cannot be
// oriented, and which winding each edge-connected patch keeps.
enum class WindingPolicy {
  // trimesh fix_normals: edges of one or 3+ faces are not crossed (as in trimesh's
  // face_adjacency), a non-orientable patch keeps the winding each face gets when the
  // traversal first reaches it, and each patch keeps the winding of its lowest face.
  Trimesh,
  // dataset repair: an edge of 3+ faces or a non-orientable patch refuses the whole mesh
  // (returns -1, faces unchanged); each patch keeps the winding of the majority of its faces.
  MajorityOrRefuse,
};

// Consistent winding per edge-connected patch: breadth first from the lowest unvisited face,
// across edges shared by exactly two faces (edge_map.hpp's edge order), a neighbour is
// flipped relative to a face when both run their shared edge the same way. Returns the number
// of faces flipped, or -1 when the policy refuses. F  #F by 3 with corners in
// [0, num_vertices), changed in place. [O(F + V)]
int64_t fix_winding(std::vector<Face>& F, int32_t num_vertices, WindingPolicy policy);
inline int64_t fix_winding(Mesh& m, WindingPolicy policy = WindingPolicy::Trimesh) {
  return fix_winding(m.F, static_cast<int32_t>(m.V.size()), policy);
}
// For dataset meshes; the result still needs clean_and_sort for the reference's face order.
inline int64_t fix_winding(QuantMesh& m, WindingPolicy policy) {
  return fix_winding(m.F, static_cast<int32_t>(m.V.size()), policy);
}

// Signed volume by the divergence theorem (sum of det(a, b, c) / 6 over faces): positive for
// a closed, outward-wound mesh; for an open mesh it is still what trimesh compares. [O(F)]
double signed_volume(const Mesh& m);

// Flips every face when signed_volume(m) < 0. Returns whether it did. [O(F)]
bool fix_inversion(Mesh& m);

struct OrientReport {
  int64_t flipped = 0;    // faces flipped by fix_winding
  bool inverted = false;  // all faces flipped by fix_inversion
};

// fix_winding (Trimesh), then fix_inversion (trimesh fix_normals with multibody=False). [O(F + V)]
OrientReport fix_normals(Mesh& m);

}  // namespace treemesh
