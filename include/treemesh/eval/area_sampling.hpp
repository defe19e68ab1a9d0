#pragma once
// Uniform surface sampling by area, local to eval until mesh/sampling.hpp lands on main.
#include <cstdint>
#include <vector>

#include "treemesh/mesh/mesh.hpp"

namespace treemesh::eval {

struct SurfaceSamples {
  std::vector<Vec3> points;     // #N by 3
  std::vector<int32_t> faces;   // #N face index each point lies on
};

// n points uniform on the surface (face chosen with probability area / total area, point
// uniform in the face by the sqrt barycentric rule), deterministic for a given seed.
// Zero-area faces are never chosen; throws Error when the whole mesh has zero area.
// [O(F + n log F)]
SurfaceSamples sample_by_area(const Mesh& m, int64_t n, uint64_t seed);

}  // namespace treemesh::eval
