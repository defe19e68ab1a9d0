#pragma once
// The one home of file I/O: whole-file reads, positional reads of an open file, and files
// written atomically (a temp file in the same folder, fsync, rename; removed unless committed),
// so that no reader ever sees a half-written output.
#include <cstddef>
#include <cstdint>
#include <string>

namespace treemesh {

// Reads a whole file; throws Error "PATH: cannot open: REASON". [O(size)]
std::string read_file(const std::string& path);

// Writes `bytes` to `path` atomically. Throws Error "PATH: ..." and leaves nothing behind on
// failure. [O(size)]
void write_file_atomic(const std::string& path, const std::string& bytes);

// A file opened for reading at offsets (pread), closed when it goes.
class ReadOnlyFile {
 public:
  ReadOnlyFile() = default;
  // Throws Error "PATH: cannot open: REASON" or "PATH: not a regular file". [O(1)]
  static ReadOnlyFile open(const std::string& path);
  ReadOnlyFile(ReadOnlyFile&& o) noexcept : fd_(o.fd_), size_(o.size_) { o.fd_ = -1; }
  ReadOnlyFile& operator=(ReadOnlyFile&& o) noexcept;
  ReadOnlyFile(const ReadOnlyFile&) = delete;
  ReadOnlyFile& operator=(const ReadOnlyFile&) = delete;
  ~ReadOnlyFile();

  uint64_t size() const { return size_; }  // at open
  // Reads exactly n bytes at offset (short reads and EINTR retried); false on an error or at
  // the end of the file. [O(n)]
  bool read_at(uint64_t offset, void* dst, size_t n) const;

 private:
  int fd_ = -1;
  uint64_t size_ = 0;
};

// A file written in place of `path` only when commit() succeeds: the bytes go to a temp file
// beside it (PATH.tmp-PID-RANDOM), which the destructor removes unless committed. Errors name
// `path`. Not copyable. [each call O(bytes)]
class AtomicFile {
 public:
  explicit AtomicFile(const std::string& path);  // creates the temp file; throws Error
  ~AtomicFile();
  AtomicFile(const AtomicFile&) = delete;
  AtomicFile& operator=(const AtomicFile&) = delete;

  void append(const void* data, size_t n);                   // at the end of what is written
  void write_at(uint64_t offset, const void* data, size_t n);  // anywhere (the file grows)
  void resize(uint64_t size);                                // truncate or extend with zeros
  void commit();  // fsync, close, rename into place
  const std::string& path() const { return path_; }

 private:
  std::string path_, tmp_;
  int fd_ = -1;
  uint64_t end_ = 0;
  bool committed_ = false;
};

}  // namespace treemesh
