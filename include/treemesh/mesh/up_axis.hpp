#pragma once
// Which axis of a file or of a model's training frame points up. treemesh's own frame (its
// readers, datasets, renderer, viewer) is Z up; most OBJ and glTF files, and the published
// TreeMeshGPT weights (trained on Objaverse), are Y up.
#include <cstdint>
#include <string>
#include <vector>

#include "treemesh/mesh/formats/point_cloud.hpp"  // Point3f
#include "treemesh/mesh/mesh.hpp"

namespace treemesh {

enum class UpAxis : uint8_t { Z, Y };

UpAxis parse_up_axis(const std::string& name);  // "y" or "z"; throws Error otherwise
const char* to_string(UpAxis up);               // "y" or "z"

// Turns a mesh whose up axis is `up` Z up (treemesh's frame: the renderer, the viewer, the
// dataset): Y up is rotated (x, y, z) -> (x, -z, y), a rotation, so winding is kept. [O(V)]
void turn_z_up(Mesh& m, UpAxis up);
void turn_z_up(std::vector<Vec3>& points, UpAxis up);
// Turns a mesh or points whose up axis is `from` to up axis `to` (Z to Y is the inverse
// rotation (x, y, z) -> (x, z, -y)); no-op when they are equal. [O(V)]
void turn_up(Mesh& m, UpAxis from, UpAxis to);
void turn_up(std::vector<Vec3>& points, UpAxis from, UpAxis to);
void turn_up(std::vector<Point3f>& points, UpAxis from, UpAxis to);

}  // namespace treemesh
