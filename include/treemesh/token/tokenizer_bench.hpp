#pragma once
// In-process tokenizer speed measurement, shared by `treemesh bench tokenize` and docs.
#include <string>
#include <vector>

#include "treemesh/mesh/mesh.hpp"

namespace treemesh {

struct TokenizerTiming {
  std::string name;
  int64_t faces = 0;
  double prepare_s = 0;  // normalize + quantize + clean + sort (median)
  double encode_s = 0;   // encode_traversal + decoder sequence (median)
  double decode_s = 0;   // decode_sequence (median)
};

// Times the tokenizer on `m` (file reading excluded): median of `repeats` runs each.
// Throws Error if the mesh is not tokenizable at `bits`. [O(repeats F log F)]
TokenizerTiming time_tokenizer(const std::string& name, const Mesh& m, int bits, int repeats);

}  // namespace treemesh
