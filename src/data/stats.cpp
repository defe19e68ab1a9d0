// Dataset statistics (see stats.hpp).
#include "treemesh/data/stats.hpp"

#include <algorithm>
#include <cmath>
#include <map>

#include <fmt/format.h>

namespace treemesh {
namespace {
const char* kSplits[] = {"train", "val", "eval", "unassigned"};

struct Histogram {
  int64_t lo = 0, width = 1;
  std::vector<std::map<std::string, int64_t>> bins;  // per bin: split -> count
};

Histogram histogram(const Dataset& d, int nbins, int64_t DatasetSample::*field) {
  Histogram h;
  int64_t hi = 1;
  for (auto& s : d.samples()) hi = std::max(hi, s.*field);
  h.width = std::max<int64_t>(1, (hi + nbins) / nbins);
  h.bins.resize(nbins);
  for (auto& s : d.samples()) h.bins[std::min<int64_t>(nbins - 1, (s.*field) / h.width)][s.split]++;
  return h;
}

std::string text_histogram(const std::string& title, const Histogram& h) {
  int64_t top = 1;
  for (auto& b : h.bins) {
    int64_t t = 0;
    for (auto& [k, v] : b) t += v;
    top = std::max(top, t);
  }
  std::string out = title + "\n";
  for (size_t i = 0; i < h.bins.size(); ++i) {
    int64_t t = 0;
    for (auto& [k, v] : h.bins[i]) t += v;
    int len = int(std::lround(50.0 * double(t) / double(top)));
    out += fmt::format("{:>7}-{:<7} {:>6} {}\n", h.lo + i * h.width, h.lo + (i + 1) * h.width - 1, t,
                       std::string(len, '#'));
  }
  return out;
}
}  // namespace

std::string dataset_stats_text(const Dataset& d, int bins) {
  std::map<std::string, std::map<std::string, int64_t>> per;
  std::map<std::string, int64_t> faces_sum;
  for (auto& s : d.samples()) per[s.source][s.split]++;
  std::string out = fmt::format("dataset {}: {} meshes, {} bits{}\n", d.dir(), d.size(), d.bits(),
                                d.is_shard() ? " (shard: not deduplicated, no split)" : "");
  out += fmt::format("{:<14} {:>7} {:>7} {:>7} {:>7}\n", "source", "train", "val", "eval", "total");
  std::map<std::string, int64_t> tot;
  for (auto& [src, m] : per) {
    int64_t t = 0;
    for (auto& [k, v] : m) t += v, tot[k] += v;
    out += fmt::format("{:<14} {:>7} {:>7} {:>7} {:>7}\n", src, m["train"], m["val"], m["eval"], t);
  }
  out += fmt::format("{:<14} {:>7} {:>7} {:>7} {:>7}\n", "all", tot["train"], tot["val"], tot["eval"], d.size());
  if (d.size() > 0) {
    std::vector<int64_t> f, q;
    for (auto& s : d.samples()) f.push_back(s.faces), q.push_back(s.sequence_length);
    std::sort(f.begin(), f.end());
    std::sort(q.begin(), q.end());
    auto med = [](const std::vector<int64_t>& v) { return v[v.size() / 2]; };
    out += fmt::format("faces: min {} median {} max {}; sequence length: min {} median {} max {}\n",
                       f.front(), med(f), f.back(), q.front(), med(q), q.back());
  }
  out += text_histogram("faces", histogram(d, bins, &DatasetSample::faces));
  out += text_histogram("sequence length (decoder steps, 2F + 4C + 1)",
                        histogram(d, bins, &DatasetSample::sequence_length));
  return out;
}

std::string dataset_stats_svg(const Dataset& d, int bins) {
  const int W = 900, H = 320, pad = 50;
  const char* colors[] = {"#3b7dd8", "#e8a33d", "#4caf50", "#999999"};
  std::string svg = fmt::format(
      "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{}\" height=\"{}\" font-family=\"sans-serif\" font-size=\"12\">\n"
      "<rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n", W, 2 * H);
  auto panel = [&](int y0, const std::string& title, const Histogram& h) {
    int64_t top = 1;
    for (auto& b : h.bins) {
      int64_t t = 0;
      for (auto& [k, v] : b) t += v;
      top = std::max(top, t);
    }
    const double bw = double(W - 2 * pad) / h.bins.size();
    svg += fmt::format("<text x=\"{}\" y=\"{}\" font-size=\"14\">{}</text>\n", pad, y0 + 20, title);
    for (size_t i = 0; i < h.bins.size(); ++i) {
      double y = y0 + H - pad;
      for (int si = 0; si < 4; ++si) {
        auto it = h.bins[i].find(kSplits[si]);
        if (it == h.bins[i].end()) continue;
        double hh = (H - 2 * pad - 10) * double(it->second) / double(top);
        y -= hh;
        svg += fmt::format("<rect x=\"{:.1f}\" y=\"{:.1f}\" width=\"{:.1f}\" height=\"{:.1f}\" fill=\"{}\"/>\n",
                           pad + i * bw, y, bw - 1, hh, colors[si]);
      }
      if (i % 4 == 0)
        svg += fmt::format("<text x=\"{:.1f}\" y=\"{}\">{}</text>\n", pad + i * bw, y0 + H - pad + 15, h.lo + i * h.width);
    }
    svg += fmt::format("<text x=\"5\" y=\"{}\">{}</text>\n", y0 + pad, top);
    for (int si = 0; si < 3; ++si)
      svg += fmt::format("<rect x=\"{}\" y=\"{}\" width=\"10\" height=\"10\" fill=\"{}\"/><text x=\"{}\" y=\"{}\">{}</text>\n",
                         W - 200 + si * 65, y0 + 10, colors[si], W - 186 + si * 65, y0 + 20, kSplits[si]);
  };
  panel(0, fmt::format("faces per mesh ({} meshes)", d.size()), histogram(d, bins, &DatasetSample::faces));
  panel(H, "sequence length (2F + 4C + 1)", histogram(d, bins, &DatasetSample::sequence_length));
  return svg + "</svg>\n";
}

}  // namespace treemesh
