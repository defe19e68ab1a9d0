#pragma once
// Reading a built dataset (dataset build / merge): DATASET/manifest.json lists the samples
// with their split, source, licence, sizes and where their record lies; shard-NNNNN.tmds
// hold the records (shard_format.hpp). For the training and evaluation code.
//   Dataset d = Dataset::open("/work/data/corpus-7bit");
//   for (int64_t i : d.split("train")) { SampleMeshes s = d.load(i); ... }
// s.quant is the cleaned mesh at the dataset's bits (ready for encode_traversal); s.fine is
// the normalized mesh at 16-bit precision: fine_to_float(s.fine) gives the float mesh to
// re-augment (spec section 6) before quantize_and_clean.
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "treemesh/data/shard_format.hpp"
#include "treemesh/data/training_sample.hpp"

namespace treemesh {

struct DatasetSample {
  int64_t index = 0;
  std::string path, package, source, license, family, split;
  int64_t faces = 0, vertices = 0, components = 0, sequence_length = 0;
};

class Dataset {
 public:
  // Reads and checks the manifest (format, version, every record inside its shard).
  // Throws Error "DATASET: ..." [O(samples)]
  static Dataset open(const std::string& dir);

  int bits() const { return bits_; }
  bool is_shard() const { return kind_ == "shard"; }
  int64_t size() const { return int64_t(samples_.size()); }
  const std::vector<DatasetSample>& samples() const { return samples_; }
  const DatasetSample& sample(int64_t i) const;
  // Indices of the samples of a split ("train", "val", "eval"), ascending.
  std::vector<int64_t> split(const std::string& name) const;
  const nlohmann::json& manifest() const { return manifest_; }
  const std::string& dir() const { return dir_; }

  // Loads sample i (reads its record, checks CRC and indices). Thread-safe. [O(record)]
  SampleMeshes load(int64_t i) const;
  QuantMesh load_quant(int64_t i) const { return load(i).quant; }
  Mesh load_float(int64_t i) const { return fine_to_float(load(i).fine); }

 private:
  std::string dir_, kind_;
  int bits_ = 7;
  nlohmann::json manifest_;
  std::vector<DatasetSample> samples_;
  struct Where {
    std::string shard;
    uint64_t offset = 0, length = 0;
    uint32_t crc = 0;
  };
  std::vector<Where> where_;
};

inline constexpr int kDatasetFormatVersion = 1;

// A built dataset's float meshes (its 16-bit normalized copies) as a training MeshSource;
// length_hint from the manifest's sequence length. The Dataset must outlive the source. [O(1)]
std::unique_ptr<MeshSource> make_dataset_source(const Dataset& d);

}  // namespace treemesh
