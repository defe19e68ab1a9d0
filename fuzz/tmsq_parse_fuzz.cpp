// Fuzz target: an arbitrary byte string as a sequence file (.tmsq binary or JSON, chosen by
// content); a file that parses is decoded back into faces. Built as ckpt_open_fuzz.cpp says.
#include <cstdint>
#include <string_view>

#include "treemesh/error.hpp"
#include "treemesh/token/sequence_file.hpp"
#include "treemesh/token/tree_sequence.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  try {
    const treemesh::SequenceFile s =
        treemesh::parse_sequence(std::string_view(reinterpret_cast<const char*>(data), size), "fuzz.tmsq");
    treemesh::decode_traversal(s.traversal, static_cast<int32_t>(s.mesh.V.size()));
  } catch (const treemesh::Error&) {
  }
  return 0;
}
