#pragma once
// Training-time augmentation and re-normalization (spec section 6, the reference's
// process_mesh with augment=True): center the bounding box, scale each axis by U(0.75, 0.95),
// with probability 0.3 rotate +-90 degrees about x or about y, rotate about z by a uniform
// angle, then scale the diagonal to 1, x0.97 if outside [-0.5, 0.5], clip.
#include <cstdint>
#include <random>

#include "treemesh/mesh/mesh.hpp"

namespace treemesh {

struct AugmentOptions {
  double scale_min = 0.75, scale_max = 0.95;  // per-axis scale range
  double upright_probability = 0.3;           // +-90 degrees about x or y
  bool rotate_z = true;                       // uniform angle about z (up)
};

// The random draws of one augmentation (kept so a test or log can say what was applied).
struct AugmentDraw {
  double scale[3] = {1, 1, 1};
  int upright_axis = -1;       // -1 none, 0 about x, 1 about y
  double upright_angle = 0;    // +-pi/2
  double z_angle = 0;          // radians
};

// Draws the parameters from `rng`. [O(1)]
AugmentDraw draw_augmentation(const AugmentOptions& opt, std::mt19937_64& rng);

// Centers `m`'s bounding box, applies `d` to every vertex, then scales the diagonal to 1,
// x0.97 when outside [-0.5, 0.5], and clips (the order of the reference). [O(V)]
void apply_augmentation(Mesh& m, const AugmentDraw& d);

}  // namespace treemesh
