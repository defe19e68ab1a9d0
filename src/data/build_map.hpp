#pragma once
// Internal to dataset build/merge: the per-file phase and the candidate it produces.
#include <cstdint>
#include <string>

#include <nlohmann/json.hpp>

#include "treemesh/data/build.hpp"
#include "treemesh/data/shard_format.hpp"

namespace treemesh::detail {

// One input file after phase 1. `meta` holds everything the manifest needs (path, package,
// version, source, eval, license, copyright, family, one_per_family, preference, faces,
// vertices, components, sequence_length, hash); `reason` is empty for a candidate.
struct MapResult {
  nlohmann::json meta;
  std::string reason, detail;
  SampleMeshes meshes;  // only for candidates
};

struct InputFile {
  std::string path;  // on disk
  std::string key;   // "ROOTNAME/relative/path": stable across machines, sort key
  int64_t size = 0, mtime = 0;
};

// Files to read under the inputs (regular files and links to them, one per target), with
// a mesh extension, sorted by key. [O(files log files)]
std::vector<InputFile> collect_inputs(const std::vector<std::string>& inputs);

// Phase 1 for one file. Never throws for bad input: that becomes a reason. [O(file)]
MapResult map_file(const InputFile& f, const BuildOptions& opt);

uint64_t fnv1a(const void* data, size_t n, uint64_t h = 1469598103934665603ull);
uint64_t geometry_hash(const QuantMesh& q);

// Phase 2 and output (shared by build and merge). `rejected` already holds phase-1
// rejections. Writes DATASET atomically file by file, manifest last.
BuildSummary reduce_and_write(std::vector<MapResult> candidates, nlohmann::json rejected,
                              const nlohmann::json& options, const BuildOptions& opt,
                              int64_t files, bool shard_only);

}  // namespace treemesh::detail
