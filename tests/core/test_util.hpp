#pragma once
// Helpers shared by the core tests: paths to shared data and generated meshes.
#include <string>

#include "treemesh/mesh/mesh.hpp"

namespace treemesh::test {

inline std::string shared_dir() { return TREEMESH_SHARED_DIR; }
inline std::string fixtures_dir() { return TREEMESH_TEST_DATA; }
inline std::string cli() { return TREEMESH_CLI; }

// Generated meshes (counter-clockwise seen from outside).
Mesh grid_mesh(int nx, int ny);                 // open n x m quad grid, 2 nx ny faces
Mesh uv_sphere(int rings, int segments);        // closed
Mesh torus(int rings, int segments, double R = 0.35, double r = 0.12);
Mesh open_strip(int n);                         // a single triangle strip
Mesh concat(const Mesh& a, const Mesh& b, double dx);  // b shifted by dx along x

// Runs a shell command, returns exit status; stdout+stderr go to *output.
int run(const std::string& cmd, std::string* output = nullptr);
std::string temp_dir();  // fresh per call

}  // namespace treemesh::test
