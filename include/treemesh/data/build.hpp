#pragma once
// `dataset build`: turns folders of meshes into a versioned dataset (docs/dataset.md).
// Two phases:
//  1. map, per file and in parallel: read (game formats and assimp), Z up, normalize,
//     quantize and clean, face-count limits, tokenizability, projection filter. Results go
//     to a journal (DATASET/.work/) so an interrupted build resumes where it stopped.
//  2. reduce, over all files at once: exact duplicates (hash of the quantized geometry),
//     one pose per MegaGlest unit, near-duplicates inside an asset family (silhouette IoU),
//     deterministic split by hash of the family, then shards, manifest and ATTRIBUTION.
// With --shard I/N only file i (in sorted order) with i % N == I is mapped and the output
// is a shard dataset (phase 1 results, no reduce); `dataset merge` runs phase 2 on the union
// of shards and gives the same dataset as a one-shot build.
#include <cstdint>
#include <map>
#include <string>
#include <vector>

namespace treemesh {

struct BuildOptions {
  std::vector<std::string> inputs;  // SRC_DIR... (files are found recursively)
  std::string output;               // DATASET folder
  int bits = 7;
  int64_t min_faces = 50, max_faces = 5500;  // after cleaning
  bool projection_filter = true;
  int view_resolution = 128;
  double min_view_area = 0.01;         // reject when a silhouette fills less of its image
  double min_cluster_fraction = 0.02;  // clusters smaller than this share are ignored
  int max_clusters = 1;
  bool dedup = true;
  double near_duplicate_iou = 0.95;    // same family, IoU >= this and faces within 10%
  int shard_index = 0, shard_count = 1;
  int threads = 2;
  int val_permille = 50;               // share of train families that go to val
  std::vector<std::string> eval_sources = {"minetest"};
  std::string up = "auto";             // auto | y | z: up axis of assimp-read files
  int samples_per_shard = 512;
  bool progress = true;
};

// Counts a build prints and keeps in the manifest.
struct BuildSummary {
  int64_t files = 0, kept = 0;
  std::map<std::string, int64_t> rejected;                          // reason -> count
  std::map<std::string, std::map<std::string, int64_t>> per_source; // source -> split -> count
  double seconds = 0;
};

// Runs the build (or a shard of it). Throws Error for unusable options or output problems;
// unreadable inputs are counted, not thrown. [O(total input size)]
BuildSummary build_dataset(const BuildOptions& opt);

// Runs phase 2 over the union of shard datasets (or any datasets) into `output`.
BuildSummary merge_datasets(const std::vector<std::string>& inputs, const std::string& output,
                            bool progress = true);

// The rejection table and per-source counts as printed by the CLI.
std::string format_summary(const BuildSummary& s);

}  // namespace treemesh
