#pragma once
// The projection filter of the paper: the three orthographic silhouettes of a quantized mesh
// (looking down z, y and x), their filled area and their 8-connected clusters. Meshes whose
// silhouette in some view is tiny (flat cards seen edge-on, decals, poles) or falls apart
// into several clusters (scattered props) are rejected for training. The images also serve
// the near-duplicate test (intersection over union of the silhouettes).
#include <array>
#include <cstdint>
#include <vector>

#include "treemesh/mesh/mesh.hpp"

namespace treemesh {

struct Silhouettes {
  int resolution = 0;
  std::array<std::vector<uint8_t>, 3> image;  // view k drops axis 2-k: (x,y), (x,z), (y,z)
  std::array<double, 3> area{};               // filled fraction of the image, per view
  std::array<int, 3> clusters{};              // 8-connected clusters >= min_cluster_fraction
};

// Rasterizes every face (pixel centres inside the projected triangle, plus the pixels its
// edges pass through, so thin faces still show). Clusters smaller than `min_cluster_fraction`
// of the view's filled pixels are not counted. [O(F * covered pixels + 3 R^2)]
Silhouettes render_silhouettes(const QuantMesh& m, int resolution = 128,
                               double min_cluster_fraction = 0.02);

// Mean over the three views of |A and B| / |A or B|; 1 for identical images. [O(R^2)]
double silhouette_iou(const Silhouettes& a, const Silhouettes& b);

}  // namespace treemesh
