// Target kinds of a decoder sequence (target_kind.hpp).
#include "treemesh/token/target_kind.hpp"

#include "treemesh/error.hpp"

namespace treemesh {

const char* target_kind_name(TargetKind k) {
  switch (k) {
    case TargetKind::Stop: return "stop";
    case TargetKind::Eos: return "eos";
    case TargetKind::Copy: return "copy";
    case TargetKind::New: return "new";
  }
  return "?";
}

std::vector<TargetKind> target_kinds(const DecoderSequence& s) {
  if (s.inputs.size() != s.targets.size())
    fail("target kinds: {} inputs but {} targets", s.inputs.size(), s.targets.size());
  std::vector<TargetKind> kinds(s.targets.size());
  std::vector<bool> seen;
  auto mark = [&](int32_t v, size_t n, const char* what) {
    if (v == kNoVertex) return;
    if (v < 0) fail("target kinds: position {}: {} {} is not a vertex index", n, what, v);
    if (size_t(v) >= seen.size()) seen.resize(size_t(v) + 1, false);
    seen[size_t(v)] = true;
  };
  for (size_t n = 0; n < s.targets.size(); ++n) {
    mark(s.inputs[n][0], n, "input");
    mark(s.inputs[n][1], n, "input");
    const int32_t t = s.targets[n];
    if (t == kStop) {
      kinds[n] = TargetKind::Stop;
    } else if (t == kEos) {
      kinds[n] = TargetKind::Eos;
    } else {
      if (t < 0) fail("target kinds: position {}: target {} is neither a vertex, STOP nor EOS", n, t);
      kinds[n] = size_t(t) < seen.size() && seen[size_t(t)] ? TargetKind::Copy : TargetKind::New;
      mark(t, n, "target");
    }
  }
  return kinds;
}

}  // namespace treemesh
