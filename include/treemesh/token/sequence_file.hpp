#pragma once
// Sequence files, written by `treemesh tokenize` and read by `treemesh detokenize`.
// Two forms of the same content (docs/sequence-format.md):
//  - JSON (".json"): format "treemesh-sequence", version, quant_bits, vertices_q, faces,
//    components[i].inputs / .targets (the raw traversal; -1 = STOP), n_faces, n_seq.
//    The golden files in ../shared/golden read as this form (format/version optional).
//  - binary (".tmsq"): magic "TMSQ", u32 version, then the same data; CRC-32 at the end.
#include <string>
#include <string_view>

#include "treemesh/mesh/mesh.hpp"
#include "treemesh/token/tree_sequence.hpp"

namespace treemesh {

constexpr int kSequenceFormatVersion = 1;

struct SequenceFile {
  QuantMesh mesh;        // sorted vertices and the faces as given
  Traversal traversal;
};

std::string sequence_to_json(const SequenceFile& s);
std::string sequence_to_binary(const SequenceFile& s);
// Parse either form (detected by content). Throws Error "WHERE: what is wrong" (binary:
// "WHERE offset N: ..." where a field is cut or wrong). [O(size)]
SequenceFile parse_sequence(std::string_view bytes, const std::string& where);

SequenceFile read_sequence_file(const std::string& path);
void write_sequence_file(const SequenceFile& s, const std::string& path);  // by extension

}  // namespace treemesh
