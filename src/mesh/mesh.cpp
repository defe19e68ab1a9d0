#include "treemesh/mesh/mesh.hpp"

#include <cmath>

#include "treemesh/error.hpp"

namespace treemesh {

void validate(const Mesh& m) {
  for (size_t i = 0; i < m.V.size(); ++i)
    for (double c : m.V[i])
      if (!std::isfinite(c)) fail("vertex {} has a non-finite coordinate", i);
  const auto n = static_cast<int64_t>(m.V.size());
  for (size_t f = 0; f < m.F.size(); ++f)
    for (int32_t c : m.F[f])
      if (c < 0 || c >= n) fail("face {} has corner {} outside [0, {})", f, c, n);
}

void validate(const QuantMesh& m) {
  if (m.bits < 5 || m.bits > 10) fail("bit depth {} is outside 5..10", m.bits);
  const int32_t top = (1 << m.bits) - 1;
  for (size_t i = 0; i < m.V.size(); ++i)
    for (int32_t c : m.V[i])
      if (c < 0 || c > top) fail("vertex {} has coordinate {} outside [0, {}]", i, c, top);
  const auto n = static_cast<int64_t>(m.V.size());
  for (size_t f = 0; f < m.F.size(); ++f)
    for (int32_t c : m.F[f])
      if (c < 0 || c >= n) fail("face {} has corner {} outside [0, {})", f, c, n);
}

}  // namespace treemesh
