#pragma once
// Generated meshes for tests and benchmarks, consistently wound (counter-clockwise).
#include "treemesh/mesh/mesh.hpp"

namespace treemesh {

Mesh grid_mesh(int nx, int ny);            // open height-field grid, 2 nx ny faces
Mesh uv_sphere(int rings, int segments);   // closed, 2 segments (rings - 1) faces
Mesh torus(int rings, int segments, double R = 0.35, double r = 0.12);  // 2 rings segments faces
Mesh open_strip(int n);                    // one triangle strip, 2n faces
Mesh concat(const Mesh& a, const Mesh& b, double dx);  // b shifted by dx along x
// A torus with about `faces` faces whose cross-section is a fine polygon. [O(faces)]
Mesh torus_with_faces(int64_t faces);

}  // namespace treemesh
