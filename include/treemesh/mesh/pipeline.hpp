#pragma once
// The whole preprocessing path as one call: read, normalize, quantize, clean, sort.
#include <string>

#include "treemesh/mesh/quantize.hpp"

namespace treemesh {

struct PreparedMesh {
  Mesh input;           // as read (after welding exact duplicates)
  QuantMesh quantized;  // cleaned and sorted
  CleanReport report;
};

// Throws Error "PATH: ..." when the file cannot be read or nothing is left after cleaning.
// [O(file + V log V + F log F)]
PreparedMesh prepare_mesh(const std::string& path, int bits, NormalizeMode mode);

}  // namespace treemesh
