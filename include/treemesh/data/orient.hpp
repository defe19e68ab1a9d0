#pragma once
// Consistent orientation: game meshes often have a few faces wound the other way. When every
// edge has at most two faces and each edge-connected component is orientable, the faces of
// each component are flipped to agree with the majority of that component.
#include "treemesh/mesh/mesh.hpp"

namespace treemesh {

// Returns the number of faces flipped (0: already consistent), or -1 when the mesh has an
// edge with more than two faces or a non-orientable component (then `m` is unchanged).
// The result still needs clean_and_sort for the reference's face order. [O(F log F)]
int64_t orient_consistently(QuantMesh& m);

}  // namespace treemesh
