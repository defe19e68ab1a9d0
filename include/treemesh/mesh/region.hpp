#pragma once
// A region of a mesh's faces (remesh --region / --box) and the mesh split along it.
#include <cstdint>
#include <string>
#include <vector>

#include "treemesh/mesh/mesh.hpp"

namespace treemesh {

// #F flags: 1 where the face's centroid lies in the box [lo, hi] (inclusive). [O(F)]
std::vector<uint8_t> faces_in_box(const Mesh& m, const Vec3& lo, const Vec3& hi);

// #F flags from a list of face indices such as "0-99,250,300-310" (ranges inclusive). Throws
// Error naming the first item that is not an index or a range, or that is not below num_faces.
// [O(F + list)]
std::vector<uint8_t> faces_from_list(const std::string& list, int64_t num_faces);

// The faces flagged (keep_flagged true) or not flagged (false), with only the vertices they use,
// in their original order; `vertex_of_original` (optional) receives, per original vertex, its
// index in the result or -1. [O(V + F)]
Mesh select_faces(const Mesh& m, const std::vector<uint8_t>& flags, bool keep_flagged,
                  std::vector<int32_t>* vertex_of_original = nullptr);

}  // namespace treemesh
