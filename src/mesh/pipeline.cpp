#include "treemesh/mesh/pipeline.hpp"

#include "treemesh/error.hpp"
#include "treemesh/mesh/io.hpp"

namespace treemesh {

PreparedMesh prepare_mesh(const std::string& path, int bits, NormalizeMode mode) {
  if (bits < 5 || bits > 10) fail("bit depth {} is outside 5..10", bits);
  PreparedMesh p;
  p.input = read_mesh(path);
  Mesh m = p.input;
  if (mode == NormalizeMode::None)
    for (size_t i = 0; i < m.V.size(); ++i)
      for (double c : m.V[i])
        if (c < -0.5 - 1e-9 || c > 0.5 + 1e-9)
          fail("{}: --no-normalize needs coordinates in [-0.5, 0.5]; vertex {} has {}", path, i, c);
  normalize(m, mode);
  p.quantized = quantize_and_clean(m, bits, &p.report);
  if (p.quantized.F.empty())
    fail("{}: no faces left after quantizing to {} bits and cleaning ({} degenerate, {} duplicate)", path, bits,
         p.report.degenerate_faces, p.report.duplicate_faces);
  return p;
}

}  // namespace treemesh
