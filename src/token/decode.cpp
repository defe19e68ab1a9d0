// Decoding (spec sections 3 and 7): the stack rules that rebuild each input from the
// targets before it. Safe on any input: every failure becomes a problem string.
#include <fmt/format.h>


#include "treemesh/token/tree_sequence.hpp"
#include "treemesh/util/flat_hash.hpp"

namespace treemesh {

EdgeIn TreeDecoder::next_input() const {
  switch (phase_) {
    case Phase::ExpectA: return {kNoVertex, kNoVertex};
    case Phase::ExpectB: return {a_, kNoVertex};
    case Phase::ExpectC: return {a_, b_};
    case Phase::Pop: return {popped_[1], popped_[0]};
    case Phase::Done: break;
  }
  return {kNoVertex, kNoVertex};
}

Face TreeDecoder::candidate_face(int32_t w) const {
  if (phase_ == Phase::ExpectC) return {a_, b_, w};
  return {popped_[1], popped_[0], w};
}

void TreeDecoder::pop_next() {
  if (stack_.empty()) {
    phase_ = Phase::ExpectA;
    return;
  }
  popped_ = stack_.back();
  stack_.pop_back();
  phase_ = Phase::Pop;
}

bool TreeDecoder::push(int32_t target) {
  auto reject = [&](const char* why) {
    error_ = fmt::format("step {}: {} (target {})", steps_, why, target);
    phase_ = Phase::Done;
    return false;
  };
  if (phase_ == Phase::Done) return reject("target after the end of the sequence");
  if (target < kEos) return reject("target is neither a vertex, STOP nor EOS");
  ++steps_;
  if (target == kEos) {
    phase_ = Phase::Done;
    return true;
  }
  switch (phase_) {
    case Phase::ExpectA:
      if (target == kStop) return reject("STOP right after SOS");
      a_ = target;
      ++components_;
      phase_ = Phase::ExpectB;
      return true;
    case Phase::ExpectB:
      if (target == kStop) return reject("STOP right after SOS2");
      b_ = target;
      phase_ = Phase::ExpectC;
      return true;
    case Phase::ExpectC:
      if (target == kStop) {  // a component without faces: back to SOS
        pop_next();
        return true;
      }
      faces_.push_back({a_, b_, target});
      stack_.push_back({a_, b_});
      stack_.push_back({target, a_});
      stack_.push_back({b_, target});
      pop_next();
      return true;
    case Phase::Pop:
      if (target != kStop) {
        const int32_t u = popped_[0], v = popped_[1];
        faces_.push_back({v, u, target});
        stack_.push_back({target, v});
        stack_.push_back({u, target});
      }
      pop_next();
      return true;
    case Phase::Done: break;
  }
  return reject("internal: bad phase");
}

namespace {

// Shared checks on the faces a decoder produced: indices in range, no degenerate or
// duplicate faces. Bad faces are dropped and reported.
void finish(const TreeDecoder& dec, int32_t num_vertices, DecodeResult& r) {
  FlatHashMap64 seen(dec.faces().size());
  int64_t bad_index = 0, degenerate = 0, duplicate = 0;
  for (const Face& f : dec.faces()) {
    bool in_range = true;
    for (int32_t c : f) in_range &= c >= 0 && c < num_vertices && c < (1 << 21);
    if (!in_range) { ++bad_index; continue; }
    if (f[0] == f[1] || f[1] == f[2] || f[0] == f[2]) { ++degenerate; continue; }
    if (!seen.insert(cyclic_face_key(f[0], f[1], f[2]))) { ++duplicate; continue; }
    r.faces.push_back(f);
  }
  if (bad_index) r.problems.push_back(fmt::format("{} faces use a vertex index outside [0, {})", bad_index, num_vertices));
  if (degenerate) r.problems.push_back(fmt::format("{} degenerate faces (a repeated vertex) dropped", degenerate));
  if (duplicate) r.problems.push_back(fmt::format("{} duplicate faces dropped", duplicate));
  if (!dec.error().empty()) r.problems.insert(r.problems.begin(), dec.error());
  else if (!dec.done())
    r.problems.insert(r.problems.begin(),
                      fmt::format("sequence ends without EOS after {} steps ({} edges left on the stack)",
                                  dec.steps(), dec.stack_size()));
}

}  // namespace

DecodeResult decode_targets(const std::vector<int32_t>& targets, int32_t num_vertices) {
  TreeDecoder dec;
  DecodeResult r;
  for (size_t i = 0; i < targets.size(); ++i) {
    if (dec.done()) {
      if (dec.error().empty())
        r.problems.push_back(fmt::format("{} targets after EOS ignored", targets.size() - i));
      break;
    }
    if (!dec.push(targets[i])) break;
  }
  finish(dec, num_vertices, r);
  return r;
}

DecodeResult decode_sequence(const DecoderSequence& s, int32_t num_vertices) {
  DecodeResult r;
  if (s.inputs.size() != s.targets.size()) {
    r.problems.push_back(fmt::format("{} inputs but {} targets", s.inputs.size(), s.targets.size()));
    return r;
  }
  TreeDecoder dec;
  for (size_t i = 0; i < s.targets.size(); ++i) {
    if (dec.done()) {
      if (dec.error().empty())
        r.problems.push_back(fmt::format("{} steps after EOS ignored", s.targets.size() - i));
      break;
    }
    const EdgeIn want = dec.next_input();
    if (s.inputs[i] != want) {
      r.problems.push_back(fmt::format("step {}: input ({}, {}) but the stack gives ({}, {})", i,
                                       s.inputs[i][0], s.inputs[i][1], want[0], want[1]));
      break;
    }
    if (!dec.push(s.targets[i])) break;
  }
  finish(dec, num_vertices, r);
  return r;
}

DecodeResult decode_traversal(const Traversal& t, int32_t num_vertices) {
  DecoderSequence s = to_decoder_sequence(t);
  return decode_sequence(s, num_vertices);
}

}  // namespace treemesh
