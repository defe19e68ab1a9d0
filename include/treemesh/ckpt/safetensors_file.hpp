#pragma once
// Reading and streaming-writing the safetensors format (the Hugging Face hub's weights
// files), the third weights format beside .pt and .tmw (weights_source.hpp).
//
// Layout (huggingface/safetensors, "Format" in its README):
//   0      u64 little-endian  N, the header's byte count
//   8      N bytes            a UTF-8 JSON object starting with '{', padded with spaces:
//                             {"__metadata__": {string: string, ...},   (optional)
//                              NAME: {"dtype": "F32", "shape": [d0, ...],
//                                     "data_offsets": [begin, end]}, ...}
//   8 + N  the data: each tensor's row-major little-endian bytes at [begin, end) of it.
// The header is untrusted: its length is checked against the file (and a 100 MiB cap)
// before it is read, every tensor's byte count against its shape and dtype (overflow-safe)
// and the ranges against each other: sorted by begin they must tile the data exactly (from
// 0, no gap, no overlap, ending at the end of the file), the format's rule against polyglot
// files and aliased tensors. Nothing is allocated from a header number before those checks.
#include <cstdint>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "treemesh/util/dtype.hpp"
#include "treemesh/util/file_io.hpp"

namespace treemesh {

inline constexpr uint64_t kMaxSafetensorsHeader = uint64_t{100} << 20;
// The __metadata__ key under which treemesh stores its weights config (a JSON object,
// serialized: metadata values must be strings).
inline constexpr const char* kSafetensorsConfigKey = "treemesh_config";


// True when the first bytes look like a safetensors file: a header length that is not
// absurd, then '{'. `head` holds the first `n` (>= 9 to say yes) bytes. [O(1)]
bool looks_like_safetensors(const unsigned char* head, size_t n);

struct SafetensorsTensor {
  std::string name;
  DType dtype = DType::Float32;
  std::vector<int64_t> shape;
  uint64_t begin = 0, end = 0;  // byte range within the data (after the header)
  int64_t numel() const { return shape_numel(shape); }
  uint64_t bytes() const { return end - begin; }
};

class SafetensorsFile {
 public:
  // Opens and validates PATH (see the layout above). Throws Error "PATH: ..." naming the
  // first problem: truncation, a lying length, bad JSON, an unknown dtype, a shape that does
  // not match its range, overlapping or gapped ranges. [O(header)]
  static SafetensorsFile open(const std::string& path);

  const std::string& path() const;
  uint64_t file_size() const;
  uint64_t header_bytes() const;  // N
  const std::map<std::string, std::string>& metadata() const;  // __metadata__ ({} if none)
  const std::vector<SafetensorsTensor>& tensors() const;       // in data order
  const SafetensorsTensor* find(const std::string& name) const;  // nullptr if absent [O(log n)]
  // Copies tensor t's bytes into dst (bytes must equal t.bytes()). [O(bytes)]
  void read_tensor(const SafetensorsTensor& t, void* dst, size_t bytes) const;

  SafetensorsFile(SafetensorsFile&&) noexcept;
  SafetensorsFile& operator=(SafetensorsFile&&) noexcept;
  ~SafetensorsFile();

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
  SafetensorsFile();
};

// Writes a safetensors file tensor by tensor (peak memory: the caller's one tensor) to
// "PATH.tmp.<pid>", fsynced and renamed onto PATH by finish(); a writer destroyed before
// finish() removes its temporary file. The header (written first) is the one
// encode_safetensors makes (util/safetensors_writer.hpp): tensors in the given order,
// back to back, the header padded with spaces to a multiple of 8 bytes.
class SafetensorsWriter {
 public:
  struct Spec {
    std::string name;
    DType dtype = DType::Float32;
    std::vector<int64_t> shape;
  };
  // Throws Error for a repeated name or a file that cannot be created. [O(tensors)]
  SafetensorsWriter(const std::string& path, const std::vector<Spec>& tensors,
                    const std::map<std::string, std::string>& metadata = {});
  // The next tensor's bytes, in the order given (bytes == numel * dtype size). [O(bytes)]
  void write_next(const void* data, size_t bytes);
  // All tensors written: fsync, rename into place. [O(1)]
  void finish();
  ~SafetensorsWriter();
  SafetensorsWriter(const SafetensorsWriter&) = delete;
  SafetensorsWriter& operator=(const SafetensorsWriter&) = delete;

 private:
  std::string path_;
  AtomicFile out_;
  std::vector<uint64_t> sizes_;
  std::vector<std::string> names_;
  size_t next_ = 0;
  bool finished_ = false;
};

}  // namespace treemesh
