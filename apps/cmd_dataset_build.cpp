// `treemesh dataset build` and `treemesh dataset merge`.
#include <cstdio>

#include "command.hpp"
#include "options.hpp"
#include "treemesh/data/build.hpp"
#include "treemesh/error.hpp"

namespace {
std::vector<std::string> split_commas(const std::string& s) {
  std::vector<std::string> out;
  for (size_t a = 0; a <= s.size();) {
    size_t b = s.find(',', a);
    if (b == std::string::npos) b = s.size();
    if (b > a) out.push_back(s.substr(a, b - a));
    a = b + 1;
  }
  return out;
}

const bool build_registered = treemesh::cli::add_command(
    "dataset build", "build a training/evaluation dataset from folders of meshes",
    [](CLI::App& sub) {
      auto o = std::make_shared<treemesh::BuildOptions>();
      auto shard = std::make_shared<std::string>();
      auto eval = std::make_shared<std::string>("minetest");
      auto no_proj = std::make_shared<bool>(false);
      auto no_dedup = std::make_shared<bool>(false);
      auto quiet = std::make_shared<bool>(false);
      sub.add_option("inputs", o->inputs, "SRC_DIR... (searched recursively)")->required();
      sub.add_option("-o,--output", o->output, "DATASET folder")->required();
      treemesh::cli::add_bits_option(sub, o->bits);
      sub.add_option("--min-faces", o->min_faces, "fewest faces after cleaning")
          ->check(CLI::Range(int64_t{1}, int64_t{100000000}))
          ->capture_default_str();
      sub.add_option("--max-faces", o->max_faces, "most faces after cleaning")
          ->check(CLI::Range(int64_t{1}, int64_t{100000000}))
          ->capture_default_str();
      sub.add_option("--shard", *shard, "I/N: map only files i with i % N == I (merge afterwards)");
      sub.add_option("--threads", o->threads, "worker threads")->check(CLI::Range(1, 1024))->capture_default_str();
      sub.add_option("--val-permille", o->val_permille, "train families sent to val, per 1000")->capture_default_str();
      sub.add_option("--eval-sources", *eval, "comma-separated sources that form the eval split")->capture_default_str();
      sub.add_option("--up", o->up, "up axis of assimp-read files: auto (OBJ/glTF/FBX/DAE are Y up), y, z")->capture_default_str();
      sub.add_flag("--no-projection-filter", *no_proj, "keep meshes with tiny or broken silhouettes");
      sub.add_option("--min-view-area", o->min_view_area, "projection filter: smallest silhouette share")->capture_default_str();
      sub.add_option("--max-clusters", o->max_clusters, "projection filter: most silhouette clusters")->capture_default_str();
      sub.add_option("--drop-nonmanifold", o->drop_nonmanifold,
                     "repair: drop faces on non-manifold edges/vertices if at most this share of faces (0 = reject)")->capture_default_str();
      sub.add_flag("--no-dedup", *no_dedup, "keep duplicates and near-duplicates");
      sub.add_option("--near-duplicate-iou", o->near_duplicate_iou, "silhouette IoU that makes a near-duplicate")->capture_default_str();
      sub.add_option("--samples-per-shard", o->samples_per_shard, "records per shard file")->capture_default_str();
      sub.add_flag("-q,--quiet", *quiet, "no progress bar");
      return [o, shard, eval, no_proj, no_dedup, quiet] {
        if (!shard->empty()) {
          int i = -1, n = -1;
          if (std::sscanf(shard->c_str(), "%d/%d", &i, &n) != 2) treemesh::fail("--shard '{}': expected I/N", *shard);
          o->shard_index = i;
          o->shard_count = n;
        }
        o->eval_sources = split_commas(*eval);
        o->projection_filter = !*no_proj;
        o->dedup = !*no_dedup;
        o->progress = !*quiet;
        auto s = treemesh::build_dataset(*o);
        std::printf("%s", treemesh::format_summary(s).c_str());
        std::printf("wrote %s%s\n", o->output.c_str(), o->shard_count > 1 ? " (shard: run dataset merge)" : "");
        return 0;
      };
    });

const bool merge_registered = treemesh::cli::add_command(
    "dataset merge", "merge datasets built with --shard into one dataset", [](CLI::App& sub) {
      auto inputs = std::make_shared<std::vector<std::string>>();
      auto output = std::make_shared<std::string>();
      auto quiet = std::make_shared<bool>(false);
      sub.add_option("inputs", *inputs, "shard datasets A B ...")->required();
      sub.add_option("-o,--output", *output, "merged DATASET folder")->required();
      sub.add_flag("-q,--quiet", *quiet, "no progress bar");
      return [inputs, output, quiet] {
        auto s = treemesh::merge_datasets(*inputs, *output, !*quiet);
        std::printf("%s", treemesh::format_summary(s).c_str());
        std::printf("wrote %s\n", output->c_str());
        return 0;
      };
    });
}  // namespace
