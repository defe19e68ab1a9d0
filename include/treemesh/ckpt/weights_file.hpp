#pragma once
// treemesh's own weights file (.tmw): a model config (JSON) plus named tensors, 64-byte
// aligned raw little-endian data, a CRC-32 per tensor and one over header + config + table.
// Written tensor by tensor to a temporary file that is renamed into place on finish(), so a
// reader never sees a half-written file; read tensor by tensor straight into caller memory.
//
// Layout (all integers little-endian):
//   0   char[8]  magic "TMW1\r\n\x1a\n"
//   8   u32      format version (kWeightsFormatVersion)
//   12  u32      tensor count
//   16  u64      config JSON bytes (J), at offset 64
//   24  u64      table bytes (T), at offset 64 + J
//   32  u64      data offset (64-aligned, >= 64 + J + T)
//   40  u64      total file size
//   48  u32      CRC-32 of config JSON + table
//   52  u32[2]   reserved (0)
//   60  u32      CRC-32 of bytes 0..59
// table entry: u32 name bytes, name, u8 dtype (DType), u8 ndim, u16 0, i64 shape[ndim],
//              u64 offset (from the data offset, 64-aligned), u64 bytes, u32 CRC-32 of data.
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "treemesh/util/dtype.hpp"
#include "treemesh/util/file_io.hpp"

namespace treemesh {

inline constexpr uint32_t kWeightsFormatVersion = 1;

struct WeightsTensor {
  std::string name;
  DType dtype = DType::Float32;
  std::vector<int64_t> shape;
  uint64_t offset = 0;  // from the start of the data section
  uint64_t bytes = 0;   // numel * dtype_size
  uint32_t crc32 = 0;
  int64_t numel() const { return shape_numel(shape); }
};

// True if the file starts with the .tmw magic (false if unreadable). [O(1)]
bool is_weights_file(const std::string& path);

class WeightsWriter {
 public:
  // Starts writing PATH (via "PATH.tmp.<pid>"); `tensors` fixes names, dtypes and shapes
  // (offsets/bytes/crc are filled in). Throws Error on duplicate names or I/O failure.
  WeightsWriter(const std::string& path, const nlohmann::json& config,
                std::vector<WeightsTensor> tensors);
  // Writes the next tensor's data (tensors in table order; `bytes` must match). [O(bytes)]
  void write_next(const void* data, size_t bytes);
  // Writes the table, fsyncs and renames the temp file to PATH; all tensors must have been
  // written. [O(table)]
  void finish();
  // Removes the temp file unless finish() succeeded.
  ~WeightsWriter();
  WeightsWriter(const WeightsWriter&) = delete;
  WeightsWriter& operator=(const WeightsWriter&) = delete;

  size_t next_index() const { return next_; }
  const std::vector<WeightsTensor>& tensors() const { return tensors_; }

 private:
  std::string path_;
  AtomicFile out_;
  std::string config_;
  std::vector<WeightsTensor> tensors_;
  uint64_t table_bytes_ = 0, data_offset_ = 0, file_size_ = 0;
  size_t next_ = 0;
  bool finished_ = false;
};

class WeightsFile {
 public:
  // Opens and validates PATH: magic, version, header and table checksums, every tensor's
  // range inside the file. Errors name the file and the problem. [O(table)]
  static WeightsFile open(const std::string& path);

  const std::string& path() const;
  uint32_t version() const;
  const nlohmann::json& config() const;
  const std::vector<WeightsTensor>& tensors() const;
  const WeightsTensor* find(const std::string& name) const;  // nullptr if absent [O(1)]
  uint64_t file_size() const;
  void set_verify_crc(bool on);  // per-tensor CRC-32 check in read_tensor (default on)
  // Copies tensor t's data into dst (bytes must equal t.bytes) and checks its CRC-32
  // unless set_verify_crc(false). [O(bytes)]
  void read_tensor(const WeightsTensor& t, void* dst, size_t bytes) const;

  WeightsFile(WeightsFile&&) noexcept;
  WeightsFile& operator=(WeightsFile&&) noexcept;
  ~WeightsFile();

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
  WeightsFile();
};

}  // namespace treemesh
