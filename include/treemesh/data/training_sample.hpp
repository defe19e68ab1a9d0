#pragma once
// One training sample prepared on the fly (spec section 6): augment and re-normalize the
// float mesh, quantize and clean, tokenize (re-drawing the augmentation while the result is
// not tokenizable, as the reference retries), sample the point cloud (uniform by area, with
// probability 0.5 Gaussian noise of sigma ~ U(0, 0.002)). Everything is drawn from a seed,
// so sample k of a run is the same whenever and wherever it is prepared (resume, ranks).
#include <array>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "treemesh/data/augment.hpp"
#include "treemesh/mesh/mesh.hpp"
#include "treemesh/token/tree_sequence.hpp"

namespace treemesh {

// Where the float meshes come from: a built dataset or a list of mesh files.
class MeshSource {
 public:
  virtual ~MeshSource() = default;
  virtual int64_t size() const = 0;
  // The mesh of item i (any placement and scale; it is re-normalized). Thread-safe.
  virtual Mesh load(int64_t i) const = 0;
  virtual std::string name(int64_t i) const = 0;
  // Sequence length hint used for length bucketing (0 = unknown).
  virtual int64_t length_hint(int64_t i) const { return 0; }
};

// Mesh files (OBJ/PLY/GLB via assimp, or the game formats), read once and kept in memory.
// Throws Error naming the first unreadable file. [O(total size)]
std::unique_ptr<MeshSource> make_file_source(const std::vector<std::string>& paths);

// Items 0..a.size()-1 are a's, the rest b's (names and hints passed through). Both sources
// must outlive the result. [O(1)]
std::unique_ptr<MeshSource> make_concat_source(const MeshSource& a, const MeshSource& b);

struct SampleOptions {
  int bits = 7;
  int64_t points = 8192;
  bool augment = true;
  AugmentOptions augmentation;
  double noise_probability = 0.5, noise_sigma_max = 0.002;
  int max_attempts = 8;        // augmentation draws before falling back to no augmentation
  int64_t max_faces = 5500;    // after cleaning; larger samples are refused
};

struct PreparedSample {
  DecoderSequence sequence;                  // to_training_sequence(to_decoder_sequence(...))
  std::vector<IVec3> vertices;               // quantized (x, y, z), sorted as the tokenizer wants
  std::vector<std::array<float, 3>> points;  // [points, 3]
  int attempts = 1;                          // augmentation draws used
  bool augmented = false;                    // false when every draw failed (plain mesh used)
  int64_t faces = 0;
};

// Prepares one sample from `mesh` with the random stream `seed`. Throws Error when even the
// un-augmented mesh cannot be tokenized or has too many faces. [O(V log V + F log F + points)]
PreparedSample prepare_sample(const Mesh& mesh, const SampleOptions& opt, uint64_t seed);

// A 64-bit mix of several integers (splitmix64 chain), for per-sample seeds. [O(n)]
uint64_t mix_seed(std::initializer_list<uint64_t> parts);

// The seed of validation sample i of a run with seed `run_seed` (the trainer's validation and
// `score --data` prepare the same samples from it). [O(1)]
inline uint64_t validation_sample_seed(uint64_t run_seed, int64_t i) {
  return mix_seed({run_seed, 0x7a1ull, uint64_t(i)});
}

}  // namespace treemesh
