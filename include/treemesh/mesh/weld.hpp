#pragma once
// Welding: vertices at equal positions become one. The one weld of the mesh library, used by
// the readers (exact float positions), clean_and_sort and generation output (grid cells) and
// mesh statistics (exact positions, sorted). Equality is exact (== per coordinate, so -0 and
// +0 are one position); grid welding is this weld after quantization.
#include <cstdint>
#include <vector>

#include "treemesh/mesh/mesh.hpp"

namespace treemesh {

// How the distinct positions are numbered.
enum class WeldOrder {
  FirstOccurrence,  // in order of each position's first vertex (streaming readers' order)
  Sorted,           // in lexicographic (x, y, z) order
};

// remap  #V: the distinct position of each input vertex, in [0, #U)
// first  #U: the lowest input vertex at each distinct position
struct Weld {
  std::vector<int32_t> remap;
  std::vector<int32_t> first;
  int32_t size() const { return static_cast<int32_t>(first.size()); }
};

// Welds equal positions of V (#V < 2^31). Throws Error naming the first vertex with a NaN
// coordinate (NaN equals nothing). [O(V log V)]
Weld weld_positions(const std::vector<Vec3>& V, WeldOrder order = WeldOrder::FirstOccurrence);
Weld weld_positions(const std::vector<IVec3>& V, WeldOrder order = WeldOrder::FirstOccurrence);

// m with equal positions merged: V the distinct positions (each the value of its lowest
// input vertex), F re-indexed with face order kept; unreferenced vertices stay. Throws Error
// naming a face with a corner outside [0, #V). [O(V log V + F)]
Mesh weld_mesh(const Mesh& m, WeldOrder order = WeldOrder::FirstOccurrence);

}  // namespace treemesh
