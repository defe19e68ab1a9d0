#pragma once
// `dataset stats`: counts per source and split, and histograms of face counts and sequence
// lengths, as text and as an SVG plot.
#include <string>

#include "treemesh/data/dataset.hpp"

namespace treemesh {

// The text report. [O(samples)]
std::string dataset_stats_text(const Dataset& d, int bins = 12);
// A standalone SVG with the two histograms (stacked bars per split). [O(samples)]
std::string dataset_stats_svg(const Dataset& d, int bins = 24);

}  // namespace treemesh
