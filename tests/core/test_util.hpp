#pragma once
// Helpers shared by the core tests: paths to shared data and generated meshes.
#include <string>

#include "treemesh/mesh/mesh.hpp"
#include "primitives.hpp"

namespace treemesh::test {

inline std::string shared_dir() { return TREEMESH_SHARED_DIR; }
inline std::string fixtures_dir() { return TREEMESH_TEST_DATA; }
inline std::string cli() { return TREEMESH_CLI; }

// Runs a shell command, returns exit status; stdout+stderr go to *output.
int run(const std::string& cmd, std::string* output = nullptr);
std::string temp_dir();  // fresh per call

}  // namespace treemesh::test
