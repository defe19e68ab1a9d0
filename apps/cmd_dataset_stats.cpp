// `treemesh dataset stats DATASET`: counts and histograms, text and SVG.
#include <cstdio>
#include <filesystem>

#include "command.hpp"
#include "options.hpp"
#include "treemesh/data/stats.hpp"
#include "treemesh/mesh/io.hpp"

namespace {
const bool registered = treemesh::cli::add_command(
    "dataset stats", "counts per source and split, face and sequence-length histograms",
    [](CLI::App& sub) {
      auto dir = std::make_shared<std::string>();
      auto svg = std::make_shared<std::string>();
      sub.add_option("dataset", *dir, "DATASET folder")->required();
      sub.add_option("--svg", *svg, "also write the histograms as an SVG plot here (the dataset folder is only read)");
      return [dir, svg] {
        if (!svg->empty()) treemesh::cli::check_output_file(*svg, {}, {"svg"});
        auto d = treemesh::Dataset::open(*dir);
        std::printf("%s", treemesh::dataset_stats_text(d).c_str());
        if (!svg->empty()) {
          treemesh::write_file_atomic(*svg, treemesh::dataset_stats_svg(d));
          std::printf("plot: %s\n", svg->c_str());
        }
        return 0;
      };
    });
}  // namespace
