// Whole-file reads, positional reads and atomic writes.
#include "treemesh/util/file_io.hpp"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <random>

#include "treemesh/error.hpp"

namespace treemesh {

std::string read_file(const std::string& path) {
  const ReadOnlyFile f = ReadOnlyFile::open(path);
  std::string bytes(size_t(f.size()), '\0');
  if (!f.read_at(0, bytes.data(), bytes.size())) fail("{}: read error (or the file shrank while read)", path);
  return bytes;
}

void write_file_atomic(const std::string& path, const std::string& bytes) {
  AtomicFile f(path);
  f.append(bytes.data(), bytes.size());
  f.commit();
}

ReadOnlyFile ReadOnlyFile::open(const std::string& path) {
  ReadOnlyFile f;
  // O_NONBLOCK: opening a FIFO without a writer would wait forever; what is not a regular
  // file (a FIFO, /dev/zero, a folder) is refused before a byte is read.
  f.fd_ = ::open(path.c_str(), O_RDONLY | O_CLOEXEC | O_NONBLOCK);
  if (f.fd_ < 0) fail("{}: cannot open: {}", path, std::strerror(errno));
  struct stat st {};
  if (::fstat(f.fd_, &st) != 0) fail("{}: cannot open: {}", path, std::strerror(errno));
  if (!S_ISREG(st.st_mode))
    fail("{}: not a regular file ({})", path,
         S_ISDIR(st.st_mode) ? "a folder" : S_ISFIFO(st.st_mode) ? "a FIFO" : S_ISCHR(st.st_mode) ? "a device" : "a socket or device");
  f.size_ = static_cast<uint64_t>(st.st_size);
  return f;
}

ReadOnlyFile& ReadOnlyFile::operator=(ReadOnlyFile&& o) noexcept {
  if (this != &o) {
    if (fd_ >= 0) ::close(fd_);
    fd_ = o.fd_, size_ = o.size_;
    o.fd_ = -1;
  }
  return *this;
}

ReadOnlyFile::~ReadOnlyFile() {
  if (fd_ >= 0) ::close(fd_);
}

bool ReadOnlyFile::read_at(uint64_t offset, void* dst, size_t n) const {
  auto* p = static_cast<unsigned char*>(dst);
  while (n > 0) {
    const ssize_t got = ::pread(fd_, p, std::min<size_t>(n, size_t{1} << 30), static_cast<off_t>(offset));
    if (got < 0 && errno == EINTR) continue;
    if (got <= 0) return false;
    p += got;
    offset += static_cast<uint64_t>(got);
    n -= static_cast<size_t>(got);
  }
  return true;
}

AtomicFile::AtomicFile(const std::string& path) : path_(path) {
  std::random_device rd;
  tmp_ = fmt::format("{}.tmp-{}-{:x}", path, ::getpid(), rd());
  fd_ = ::open(tmp_.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd_ < 0) fail("{}: cannot write: {}", path, std::strerror(errno));
}

AtomicFile::~AtomicFile() {
  if (fd_ >= 0) ::close(fd_);
  if (!committed_) ::unlink(tmp_.c_str());
}

void AtomicFile::write_at(uint64_t offset, const void* data, size_t n) {
  if (fd_ < 0) fail("{}: write after commit", path_);
  auto* p = static_cast<const unsigned char*>(data);
  while (n > 0) {
    const ssize_t put = ::pwrite(fd_, p, std::min<size_t>(n, size_t{1} << 30), static_cast<off_t>(offset));
    if (put < 0 && errno == EINTR) continue;
    if (put <= 0) fail("{}: write failed: {}", path_, std::strerror(errno));
    p += put;
    offset += static_cast<uint64_t>(put);
    n -= static_cast<size_t>(put);
    end_ = std::max(end_, offset);
  }
}

void AtomicFile::append(const void* data, size_t n) { write_at(end_, data, n); }

void AtomicFile::resize(uint64_t size) {
  if (fd_ < 0) fail("{}: resize after commit", path_);
  if (::ftruncate(fd_, static_cast<off_t>(size)) != 0) fail("{}: cannot set size: {}", path_, std::strerror(errno));
  end_ = size;
}

void AtomicFile::commit() {
  if (committed_) return;
  if (fd_ < 0) fail("{}: commit after a failed commit", path_);
  const int fd = fd_;
  fd_ = -1;
  if (::fsync(fd) != 0) {
    const int e = errno;
    ::close(fd);
    fail("{}: write failed: {}", path_, std::strerror(e));
  }
  if (::close(fd) != 0) fail("{}: write failed: {}", path_, std::strerror(errno));
  if (::rename(tmp_.c_str(), path_.c_str()) != 0)
    fail("{}: cannot rename temp file into place: {}", path_, std::strerror(errno));
  committed_ = true;
}

}  // namespace treemesh
