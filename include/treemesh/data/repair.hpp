#pragma once
// Dataset repairs of a mesh that cannot be tokenized as it is. Re-orienting faces that are
// wound the other way is fix_winding(m, WindingPolicy::MajorityOrRefuse) (mesh/orient.hpp).
#include "treemesh/mesh/mesh.hpp"

namespace treemesh {

// Removes faces that repeat an earlier face with the opposite winding (the back side of a
// double-sided card or leaf: the same triangle, so the shape is unchanged). Returns how many
// were removed; the result needs clean_and_sort. [O(F log F)]
int64_t remove_backface_copies(QuantMesh& m);

// One round of the opt-in repair of `dataset build --drop-nonmanifold`: removes the faces on
// edges that have more than two faces (parts that touch after welding) or two faces running
// it the same way, or, when there are none, the faces around vertices with more than one
// boundary fan. Returns the number removed; the result needs clean_and_sort and another
// check. F  corners in [0, #V). [O(F + V)]
int64_t drop_nonmanifold_faces(QuantMesh& m);

}  // namespace treemesh
