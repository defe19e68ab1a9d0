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
// With log_allowed false the axis stays linear and values <= 0 are drawn too (gains).
std::string loss_plot_svg(const std::vector<LossSeries>& series, const std::string& title,
                          int width = 800, int height = 450, const std::string& y_label = "loss",
                          bool log_allowed = true);

// SVG documents placed side by side in one document (each keeps its own size). [O(size)]
std::string svg_side_by_side(const std::vector<std::string>& panels, int width, int height);

}  // namespace treemesh
