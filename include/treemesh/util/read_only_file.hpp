#pragma once
// A file opened for reading at offsets (pread), closed when it goes: the one file handle of
// the weights readers (ckpt/safetensors_file, ckpt/weights_file).
#include <cstddef>
#include <cstdint>
#include <string>

namespace treemesh {

class ReadOnlyFile {
 public:
  ReadOnlyFile() = default;
  // Opens `path` (O_CLOEXEC); throws Error "PATH: cannot open: REASON" or "PATH: not a regular
  // file". [O(1)]
  static ReadOnlyFile open(const std::string& path);
  ReadOnlyFile(ReadOnlyFile&& o) noexcept : fd_(o.fd_), size_(o.size_) { o.fd_ = -1; }
  ReadOnlyFile& operator=(ReadOnlyFile&& o) noexcept;
  ReadOnlyFile(const ReadOnlyFile&) = delete;
  ReadOnlyFile& operator=(const ReadOnlyFile&) = delete;
  ~ReadOnlyFile();

  uint64_t size() const { return size_; }  // at open
  bool is_open() const { return fd_ >= 0; }
  // Reads exactly n bytes at offset (retrying short reads and EINTR); false on an error or the
  // end of the file. [O(n)]
  bool read_at(uint64_t offset, void* dst, size_t n) const;

 private:
  int fd_ = -1;
  uint64_t size_ = 0;
};

}  // namespace treemesh
