#pragma once
// The loss curve of a run as a self-contained SVG (no plotting library needed to view it).
#include <string>
#include <utility>
#include <vector>

namespace treemesh {

struct LossSeries {
  std::string label, color;          // e.g. "train", "#1f77b4"
  std::vector<std::pair<double, double>> points;  // (step, loss)
  bool smooth = false;               // draw an exponential moving average as well
};

// An SVG document (width x height pixels) with axes, grid, labels and one polyline per
// series; the y axis is logarithmic when the data spans more than a factor 10. [O(points)]
std::string loss_plot_svg(const std::vector<LossSeries>& series, const std::string& title,
                          int width = 800, int height = 450);

}  // namespace treemesh
