#pragma once
// Orientation repairs. Consistent orientation: game meshes often have a few faces wound the other way. When every
// edge has at most two faces and each edge-connected component is orientable, the faces of
// each component are flipped to agree with the majority of that component.
#include "treemesh/mesh/mesh.hpp"

namespace treemesh {

// Returns the number of faces flipped (0: already consistent), or -1 when the mesh has an
// edge with more than two faces or a non-orientable component (then `m` is unchanged).
// The result still needs clean_and_sort for the reference's face order. [O(F log F)]
int64_t orient_consistently(QuantMesh& m);

// Removes faces that repeat an earlier face with the opposite winding (the back side of a
// double-sided card or leaf: the same triangle, so the shape is unchanged). Returns how many
// were removed; the result needs clean_and_sort. [O(F log F)]
int64_t remove_backface_copies(QuantMesh& m);

// One round of the opt-in repair of `dataset build --drop-nonmanifold`: removes the faces on
// edges that have more than two faces (parts that touch after welding) or, when there are
// none, the faces around vertices with more than one boundary fan. Returns the number
// removed; the result needs clean_and_sort and another check. [O(F log F)]
int64_t drop_nonmanifold_faces(QuantMesh& m);

}  // namespace treemesh
