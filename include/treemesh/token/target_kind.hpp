#pragma once
// What each target of a decoder sequence asks the model to do: stop a branch, end the mesh,
// reuse a vertex that is already in the mesh, or place a new one. The split that says
// whether a model has learned to copy (issue 11's diagnostics; `treemesh score --by-target`).
#include <cstdint>
#include <string>
#include <vector>

#include "treemesh/token/tree_sequence.hpp"

namespace treemesh {

enum class TargetKind : uint8_t {
  Stop = 0,  // kStop: close this branch
  Eos = 1,   // kEos: the mesh is done
  Copy = 2,  // a vertex index that an earlier position already used (as input or target)
  New = 3,   // a vertex index seen for the first time
};
constexpr int kTargetKinds = 4;

const char* target_kind_name(TargetKind k);  // "stop", "eos", "copy", "new"

// The kind of every target of s. A vertex counts as already in the mesh at position n when
// an input at a position <= n or a target at a position < n names it; the first SOS2 input
// of a component names the vertex its SOS target placed. Vertex indices must be >= 0 or the
// sequence's own markers; throws Error naming the position otherwise. [O(n + max index)]
std::vector<TargetKind> target_kinds(const DecoderSequence& s);

}  // namespace treemesh
