// Up axes: their names and the rotations between them (see up_axis.hpp).
#include "treemesh/mesh/up_axis.hpp"

#include "treemesh/error.hpp"

namespace treemesh {

namespace {
// Y up -> Z up is (x, y, z) -> (x, -z, y); Z up -> Y up is its inverse (x, y, z) -> (x, z, -y).
template <class P>
void turn_points(std::vector<P>& points, UpAxis from, UpAxis to) {
  if (from == to) return;
  if (from == UpAxis::Y)
    for (auto& v : points) v = {v[0], -v[2], v[1]};
  else
    for (auto& v : points) v = {v[0], v[2], -v[1]};
}
}  // namespace

void turn_up(std::vector<Vec3>& points, UpAxis from, UpAxis to) { turn_points(points, from, to); }
void turn_up(std::vector<Point3f>& points, UpAxis from, UpAxis to) { turn_points(points, from, to); }
void turn_up(Mesh& m, UpAxis from, UpAxis to) { turn_points(m.V, from, to); }
void turn_z_up(std::vector<Vec3>& points, UpAxis up) { turn_points(points, up, UpAxis::Z); }
void turn_z_up(Mesh& m, UpAxis up) { turn_points(m.V, up, UpAxis::Z); }

UpAxis parse_up_axis(const std::string& name) {
  if (name == "y") return UpAxis::Y;
  if (name == "z") return UpAxis::Z;
  fail("--up {}: expected y or z", name);
}

const char* to_string(UpAxis up) { return up == UpAxis::Y ? "y" : "z"; }

}  // namespace treemesh
