#pragma once
// A read-only zip archive reader for untrusted files: stored and deflate entries, ZIP64
// sizes and offsets, every field bounds-checked against the real file size. Entry data is
// read with pread straight into caller memory (no mapping, no whole-file buffer), so a
// 1.6 GB archive costs only what the caller allocates.
#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

namespace treemesh {

struct ZipEntry {
  std::string name;
  uint16_t method = 0;           // 0 stored, 8 deflate
  uint32_t crc32 = 0;            // of the uncompressed data
  uint64_t compressed_size = 0;  // bytes in the file
  uint64_t size = 0;             // uncompressed bytes
  uint64_t data_offset = 0;      // file offset of the first data byte (after the local header)
};

class ZipReader {
 public:
  // Opens PATH and reads its central directory and local headers; throws Error
  // "PATH: <what is wrong>" for anything that is not a well-formed archive. [O(entries)]
  static ZipReader open(const std::string& path);
  // The same over an archive held in memory (tests, fuzzing); `name` is used in messages.
  static ZipReader from_bytes(std::string bytes, const std::string& name);

  const std::string& path() const { return path_; }
  uint64_t file_size() const { return file_size_; }
  const std::vector<ZipEntry>& entries() const { return entries_; }
  const ZipEntry* find(std::string_view name) const;  // nullptr if absent [O(entries)]

  // Copies uncompressed bytes [offset, offset + n) of entry e into dst. Stored entries are
  // one pread; deflate entries are inflated from the start (skipping `offset` bytes). [O(n)
  // stored, O(offset + n) deflate]
  void read(const ZipEntry& e, uint64_t offset, void* dst, size_t n) const;
  // Copies the whole entry (n must equal e.size) and, with verify_crc, checks its CRC-32
  // (zlib's CRC runs at a few hundred MB/s: about as long as the read itself). [O(size)]
  void read_all(const ZipEntry& e, void* dst, size_t n, bool verify_crc = true) const;
  // The whole entry as a string, refusing entries larger than max_bytes. [O(size)]
  std::string read_string(const ZipEntry& e, size_t max_bytes) const;
  // pread of raw file bytes; throws Error if the range is outside the file. [O(n)]
  void pread_exact(uint64_t offset, void* dst, size_t n) const;

  ZipReader(ZipReader&& o) noexcept;
  ZipReader& operator=(ZipReader&& o) noexcept;
  ZipReader(const ZipReader&) = delete;
  ZipReader& operator=(const ZipReader&) = delete;
  ~ZipReader();

 private:
  ZipReader() = default;
  void parse();
  void inflate_range(const ZipEntry& e, uint64_t offset, void* dst, size_t n, bool whole) const;
  std::string path_;
  int fd_ = -1;
  uint64_t file_size_ = 0;
  std::vector<char> memory_;  // the archive itself when opened with from_bytes (fd_ is -1)
  std::vector<ZipEntry> entries_;
};

}  // namespace treemesh
