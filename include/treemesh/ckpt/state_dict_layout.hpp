#pragma once
// Checking a weights file against the reference TreeMeshGPT state-dict layout
// (expected_state_dict(ModelConfig), spec section 4): a validator that reports, in one
// message, exactly which keys are missing, unexpected or of the wrong shape; the rule for
// which tensors a narrowed (bf16/fp16) file may store narrowed; and the check of the fixed
// PointEmbed basis.
#include <string>
#include <vector>

#include "treemesh/util/dtype.hpp"
#include "treemesh/model/model_config.hpp"

namespace treemesh {

struct WrongShape {
  std::string name;
  std::vector<int64_t> expected, actual;
};
struct LayoutCheck {
  std::vector<std::string> missing, unexpected;  // in expected / actual order
  std::vector<WrongShape> wrong_shape;
  bool ok() const { return missing.empty() && unexpected.empty() && wrong_shape.empty(); }
  // One line: "2 missing (a, b); 1 unexpected (c); 1 wrong shape (d: expected [2] got [3])",
  // or "ok". Every offending key is named. [O(keys)]
  std::string message() const;
};
// Compares actual entries (order ignored) with the expected ones. [O(keys)]
LayoutCheck check_state_dict(const std::vector<NamedShape>& actual, const std::vector<NamedShape>& expected);
// Throws Error "WHAT: state dict does not match CONFIG: <message>" unless `actual` is exactly
// expected_state_dict(c). [O(keys)]
void require_state_dict(const std::vector<NamedShape>& actual, const ModelConfig& c, const std::string& what);

// The dtype tensor `name` (stored as `source`) gets in a file written as `requested`:
// non-floating tensors keep their dtype, and the PointEmbed basis is always float32 (its
// entries reach 402 rad; bf16 would move them by up to 0.12 rad). [O(1)]
DType stored_dtype(const std::string& name, DType source, DType requested);

// Checks the PointEmbed basis a file stores (3 x 24 values, already widened to float) against
// point_embed_basis(), allowing the rounding of the dtype it was stored in; loaders then keep
// the exact values, never the stored ones. Throws Error "WHERE: pc_encoder.point_embed.basis
// [a, j] is V, the fixed basis has W: ..." for anything else. [O(1)]
void check_point_embed_basis(const std::vector<float>& stored, DType stored_as, const std::string& where);

}  // namespace treemesh
