// `treemesh dataset stats DATASET`: counts and histograms, text and SVG.
#include <cstdio>
#include <filesystem>

#include "command.hpp"
#include "treemesh/data/stats.hpp"
#include "treemesh/mesh/io.hpp"

namespace {
const bool registered = treemesh::cli::add_command(
    "dataset stats", "counts per source and split, face and sequence-length histograms",
    [](CLI::App& sub) {
      auto dir = std::make_shared<std::string>();
      auto svg = std::make_shared<std::string>();
      sub.add_option("dataset", *dir, "DATASET folder")->required();
      sub.add_option("--svg", *svg, "write the plot here (default DATASET/stats.svg)");
      return [dir, svg] {
        auto d = treemesh::Dataset::open(*dir);
        std::printf("%s", treemesh::dataset_stats_text(d).c_str());
        std::string out = svg->empty() ? (std::filesystem::path(*dir) / "stats.svg").string() : *svg;
        treemesh::write_file_atomic(out, treemesh::dataset_stats_svg(d));
        std::printf("plot: %s\n", out.c_str());
        return 0;
      };
    });
}  // namespace
