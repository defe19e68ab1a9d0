// SVG loss curves.
#include "treemesh/train/loss_plot.hpp"

#include <algorithm>
#include <cmath>

#include <fmt/format.h>

namespace treemesh {

std::string loss_plot_svg(const std::vector<LossSeries>& series, const std::string& title, int W, int H,
                          const std::string& y_label, bool log_allowed) {
  auto drawable = [&](double y) { return std::isfinite(y) && (y > 0 || !log_allowed); };
  double x0 = 1e300, x1 = -1e300, y0 = 1e300, y1 = -1e300;
  for (auto& s : series)
    for (auto& [x, y] : s.points) {
      if (!drawable(y)) continue;
      x0 = std::min(x0, x), x1 = std::max(x1, x), y0 = std::min(y0, y), y1 = std::max(y1, y);
    }
  if (x0 > x1) x0 = 0, x1 = 1, y0 = 0.1, y1 = 1;
  if (x1 == x0) x1 = x0 + 1;
  if (y1 <= y0) y1 = y0 + std::max(0.1 * std::abs(y0), 1e-9);
  const bool logy = log_allowed && y0 > 0 && y1 / y0 > 10;
  auto fy = [&](double y) { return logy ? std::log10(y) : y; };
  const double ly0 = fy(y0), ly1 = fy(y1);
  const double L = 70, R = 20, T = 40, B = 50;
  auto px = [&](double x) { return L + (x - x0) / (x1 - x0) * (W - L - R); };
  auto py = [&](double y) { return T + (ly1 - fy(y)) / (ly1 - ly0) * (H - T - B); };
  std::string svg = fmt::format(
      "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{}\" height=\"{}\" font-family=\"sans-serif\" "
      "font-size=\"12\">\n<rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n"
      "<text x=\"{}\" y=\"22\" text-anchor=\"middle\" font-size=\"15\">{}</text>\n",
      W, H, W / 2, title);
  for (int i = 0; i <= 5; ++i) {  // grid and tick labels
    const double ty = ly0 + (ly1 - ly0) * i / 5.0, yv = logy ? std::pow(10, ty) : ty;
    const double gy = py(yv);
    svg += fmt::format("<line x1=\"{}\" y1=\"{:.1f}\" x2=\"{}\" y2=\"{:.1f}\" stroke=\"#ddd\"/>\n", L, gy, W - R, gy);
    svg += fmt::format("<text x=\"{}\" y=\"{:.1f}\" text-anchor=\"end\">{:.3g}</text>\n", L - 6, gy + 4, yv);
    const double xv = x0 + (x1 - x0) * i / 5.0, gx = px(xv);
    svg += fmt::format("<line x1=\"{:.1f}\" y1=\"{}\" x2=\"{:.1f}\" y2=\"{}\" stroke=\"#ddd\"/>\n", gx, T, gx, H - B);
    svg += fmt::format("<text x=\"{:.1f}\" y=\"{}\" text-anchor=\"middle\">{:.0f}</text>\n", gx, H - B + 16, xv);
  }
  svg += fmt::format("<text x=\"{}\" y=\"{}\" text-anchor=\"middle\">step</text>\n", (L + W - R) / 2, H - 12);
  svg += fmt::format("<text x=\"16\" y=\"{}\" text-anchor=\"middle\" transform=\"rotate(-90 16 {})\">{}{}</text>\n",
                     (T + H - B) / 2, (T + H - B) / 2, y_label, logy ? " (log)" : "");
  int legend = 0;
  for (auto& s : series) {
    auto polyline = [&](const std::vector<std::pair<double, double>>& pts, const char* extra) {
      std::string p;
      for (auto& [x, y] : pts)
        if (drawable(y)) p += fmt::format("{:.1f},{:.1f} ", px(x), py(y));
      svg += fmt::format("<polyline fill=\"none\" stroke=\"{}\" {} points=\"{}\"/>\n", s.color, extra, p);
    };
    if (s.smooth && s.points.size() > 20) {
      polyline(s.points, "stroke-opacity=\"0.25\"");
      std::vector<std::pair<double, double>> ema;
      double e = s.points[0].second;
      const double a = std::min(0.2, 10.0 / double(s.points.size()));
      for (auto& [x, y] : s.points) {
        if (std::isfinite(y)) e = (1 - a) * e + a * y;
        ema.emplace_back(x, e);
      }
      polyline(ema, "stroke-width=\"2\"");
    } else {
      polyline(s.points, s.points.size() < 50 ? "stroke-width=\"2\" stroke-dasharray=\"1 0\"" : "");
      if (s.points.size() < 50)
        for (auto& [x, y] : s.points)
          if (drawable(y))
            svg += fmt::format("<circle cx=\"{:.1f}\" cy=\"{:.1f}\" r=\"3\" fill=\"{}\"/>\n", px(x), py(y), s.color);
    }
    svg += fmt::format("<rect x=\"{}\" y=\"{}\" width=\"14\" height=\"3\" fill=\"{}\"/>"
                       "<text x=\"{}\" y=\"{}\">{}</text>\n",
                       W - R - 120, T + 10 + 16 * legend, s.color, W - R - 100, T + 15 + 16 * legend, s.label);
    ++legend;
  }
  svg += "</svg>\n";
  return svg;
}

std::string svg_side_by_side(const std::vector<std::string>& panels, int W, int H) {
  std::string svg = fmt::format(
      "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{}\" height=\"{}\">\n", W * int(panels.size()), H);
  for (size_t i = 0; i < panels.size(); ++i) {
    // a nested <svg> is positioned by x/y: put them on the panel's own root element
    std::string p = panels[i];
    const size_t at = p.find("<svg ");
    if (at != std::string::npos) p.insert(at + 5, fmt::format("x=\"{}\" y=\"0\" ", W * int(i)));
    svg += p;
  }
  svg += "</svg>\n";
  return svg;
}

}  // namespace treemesh
