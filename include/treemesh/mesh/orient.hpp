#pragma once
// Face orientation repair for generated meshes: the reference ends generation with trimesh's
// fix_normals(), which makes the winding consistent across every edge two faces share and
// then inverts the mesh when its signed volume is negative. treemesh does the same.
#include <cstdint>

#include "treemesh/mesh/mesh.hpp"

namespace treemesh {

struct OrientReport {
  int64_t flipped = 0;    // faces flipped by fix_winding
  bool inverted = false;  // all faces flipped by fix_inversion
};

// Consistent winding per edge-connected patch: breadth first from the lowest unvisited face,
// a neighbour across an edge shared by exactly two faces is flipped when it runs that edge
// in the same direction (edges of one or 3+ faces are not crossed, as in trimesh's
// face_adjacency). Non-orientable patches keep whatever the traversal reaches last. Returns
// the number of faces flipped. F  #F by 3, changed in place. [O(F log F)]
int64_t fix_winding(Mesh& m);

// Signed volume by the divergence theorem (sum of det(a, b, c) / 6 over faces): positive for
// a closed, outward-wound mesh; for an open mesh it is still what trimesh compares. [O(F)]
double signed_volume(const Mesh& m);

// Flips every face when signed_volume(m) < 0. Returns whether it did. [O(F)]
bool fix_inversion(Mesh& m);

// fix_winding, then fix_inversion (trimesh fix_normals with multibody=False). [O(F log F)]
OrientReport fix_normals(Mesh& m);

}  // namespace treemesh
