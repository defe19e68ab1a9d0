#pragma once
// Plain triangle meshes: a float mesh as read from disk and a quantized mesh on the
// integer grid the tokenizer works on. Both own flat arrays and nothing else.
#include <array>
#include <cstdint>
#include <vector>

namespace treemesh {

using Vec3 = std::array<double, 3>;
using Face = std::array<int32_t, 3>;   // corner indices, counter-clockwise
using IVec3 = std::array<int32_t, 3>;  // quantized coordinates (x, y, z)

// V  #V by 3 positions (x, y, z; z is up), F  #F by 3 vertex indices.
struct Mesh {
  std::vector<Vec3> V;
  std::vector<Face> F;
};

// A mesh on the grid [0, 2^bits - 1]^3. After `clean_and_sort` (quantize.hpp) vertices are
// unique and sorted by (z, y, x) and faces sorted and rotated as the reference does.
struct QuantMesh {
  int bits = 7;
  std::vector<IVec3> V;
  std::vector<Face> F;
};

// Throws treemesh::Error naming the first face whose corner is out of range or whose
// coordinate is not finite. [O(V + F)]
void validate(const Mesh& m);
void validate(const QuantMesh& m);

}  // namespace treemesh
