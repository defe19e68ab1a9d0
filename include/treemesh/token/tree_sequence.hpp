#pragma once
// Autoregressive Tree Sequencing (spec sections 2, 3 and 7): a quantized mesh becomes, per
// connected component, a depth-first traversal of (input edge, target) pairs; the decoder
// sequence adds SOS / SOS2 steps per component and a final EOS.
//
// Conventions (the reference's): a target is a vertex index >= 0, kStop (-1) or kEos (-2).
// Decoder-sequence inputs are pairs: SOS = (-1, -1), SOS2(a) = (a, -1), edge (u, v).
#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "treemesh/mesh/mesh.hpp"

namespace treemesh {

constexpr int32_t kStop = -1;
constexpr int32_t kEos = -2;
constexpr int32_t kNoVertex = -1;

using EdgeIn = std::array<int32_t, 2>;

// The raw traversal of one component: inputs[i] -> targets[i]; inputs[0] = (a, b).
struct ComponentTraversal {
  std::vector<EdgeIn> inputs;
  std::vector<int32_t> targets;
};

// All components, in the reference's order. Total length 2F + 2C.
struct Traversal {
  std::vector<ComponentTraversal> components;
  int64_t size() const;       // sum of component lengths
  int64_t num_faces() const;  // number of vertex targets
};

// Encodes a cleaned and sorted mesh (quantize_and_clean). Throws Error with the manifold
// issue when the mesh cannot be tokenized. [O(F)]
Traversal encode_traversal(const QuantMesh& m);

struct DecoderSequence {
  std::vector<EdgeIn> inputs;
  std::vector<int32_t> targets;
  int64_t size() const { return static_cast<int64_t>(targets.size()); }
};

// SOS -> a, SOS2(a) -> b, traversal..., per component, then SOS -> EOS. Length 2F + 4C + 1.
DecoderSequence to_decoder_sequence(const Traversal& t);

// What the reference trains on: cut right after the last vertex target, and the next
// position (a real edge input, or the final SOS) gets target EOS. [O(n)]
DecoderSequence to_training_sequence(const DecoderSequence& s);

// Incremental decoder: the rules of spec section 7 that give the next input from the
// targets so far. Used by decode_* below and by generation. Each step is O(1).
class TreeDecoder {
 public:
  enum class Phase { ExpectA, ExpectB, ExpectC, Pop, Done };

  // The input the next target is predicted from.
  EdgeIn next_input() const;
  Phase phase() const { return phase_; }
  bool done() const { return phase_ == Phase::Done; }
  size_t stack_size() const { return stack_.size(); }
  int64_t steps() const { return steps_; }
  int32_t components() const { return components_; }

  // The face that target `w` would emit now (valid in phase ExpectC and Pop).
  Face candidate_face(int32_t w) const;

  // Feeds one target. Returns false (and sets error()) for a target that the current phase
  // cannot take (STOP after SOS, a vertex index < -2, ...); the decoder is then Done.
  // A vertex target that completes a face appends it to faces().
  bool push(int32_t target);

  const std::vector<Face>& faces() const { return faces_; }
  const std::string& error() const { return error_; }

 private:
  Phase phase_ = Phase::ExpectA;
  int32_t a_ = -1, b_ = -1;
  EdgeIn popped_{-1, -1};  // the half-edge whose reverse is the current input (phase Pop)
  std::vector<EdgeIn> stack_;
  std::vector<Face> faces_;
  std::string error_;
  int64_t steps_ = 0;
  int32_t components_ = 0;
  void pop_next();
};

// Result of decoding a sequence: the faces and what was wrong with the sequence, if anything.
struct DecodeResult {
  std::vector<Face> faces;
  std::vector<std::string> problems;  // empty for a well-formed sequence
  bool ok() const { return problems.empty(); }
};

// Decodes targets alone, rebuilding inputs with the section-7 rules. Vertex targets must be
// < num_vertices. Never throws; any garbage ends in problems. [O(n)]
DecodeResult decode_targets(const std::vector<int32_t>& targets, int32_t num_vertices);

// Decodes a decoder sequence and checks that its inputs are the ones the rules give.
DecodeResult decode_sequence(const DecoderSequence& s, int32_t num_vertices);

// Decodes a raw traversal (components with their inputs). [O(n)]
DecodeResult decode_traversal(const Traversal& t, int32_t num_vertices);

// Naive baseline: faces sorted (as quantize_and_clean sorts them), 9 coordinate tokens per
// face; returns the token list (z, y, x per corner). Length 9F.
std::vector<int32_t> naive_tokens(const QuantMesh& m);

}  // namespace treemesh
