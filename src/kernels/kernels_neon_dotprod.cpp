// The int8 GEMV with Armv8.2 dotprod sdot (compiled with -march=armv8.2-a+dotprod): 16
// signed byte products summed four by four into int32 lanes per instruction, exact.
#include "simd_neon.hpp"

namespace treemesh::kernels {
namespace {

struct NeonDotprod : Neon {
  static I int8_dot(I acc, IW w, IX x) { return vdotq_s32(acc, w, x); }
};

}  // namespace

void neon_dotprod_int8_rows(void* ctx, int64_t begin, int64_t end) { int8_rows<NeonDotprod>(ctx, begin, end); }

}  // namespace treemesh::kernels
