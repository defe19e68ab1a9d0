// MeshSource over a built dataset.
#include "treemesh/data/dataset.hpp"
#include "treemesh/data/training_sample.hpp"

namespace treemesh {

namespace {

class DatasetSource final : public MeshSource {
 public:
  explicit DatasetSource(const Dataset& d) : d_(d) {}
  int64_t size() const override { return d_.size(); }
  Mesh load(int64_t i) const override { return d_.load_float(i); }
  std::string name(int64_t i) const override { return d_.sample(i).path; }
  int64_t length_hint(int64_t i) const override { return d_.sample(i).sequence_length; }

 private:
  const Dataset& d_;
};

}  // namespace

std::unique_ptr<MeshSource> make_dataset_source(const Dataset& d) { return std::make_unique<DatasetSource>(d); }

}  // namespace treemesh
