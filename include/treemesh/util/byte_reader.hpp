#pragma once
// ByteReader: the one bounds-checked little-endian cursor over untrusted bytes (game mesh
// formats, point clouds, dataset shards, .tmsq sequences, .tmw weights, zip headers,
// pickles). Every read checks the remaining length first, so hostile input ends in a
// treemesh::Error "WHERE offset N: truncated BLOCK (needs K bytes, M left)" and never reads
// out of bounds. `base` is the file offset of the first byte when the buffer is a slice of
// a file (a zip central directory, a weights table), so that errors name file offsets.
#include <cstdint>
#include <cstring>
#include <string>
#include <string_view>

#include "treemesh/error.hpp"

namespace treemesh {

class ByteReader {
 public:
  // `where` names the input in errors (usually the file path). The buffer must outlive us.
  ByteReader(std::string_view bytes, std::string where, uint64_t base = 0)
      : data_(bytes), where_(std::move(where)), base_(base) {}

  size_t offset() const { return pos_; }  // in the buffer
  uint64_t file_offset() const { return base_ + pos_; }
  size_t size() const { return data_.size(); }
  size_t remaining() const { return data_.size() - pos_; }
  bool at_end() const { return pos_ == data_.size(); }
  const std::string& where() const { return where_; }

  // Throws unless `n` bytes remain; `block` names what is being read. [O(1)]
  void need(uint64_t n, const char* block) const {
    if (n > remaining())
      fail("{} offset {}: truncated {} (needs {} bytes, {} left)", where_, file_offset(), block, n,
           remaining());
  }
  // Throws unless `count` items of `item_size` bytes remain, guarding the multiplication. [O(1)]
  void need_array(uint64_t count, uint64_t item_size, const char* block) const {
    if (item_size != 0 && count > remaining() / item_size)
      fail("{} offset {}: truncated {} ({} items of {} bytes, {} bytes left)", where_,
           file_offset(), block, count, item_size, remaining());
  }
  void skip(uint64_t n, const char* block) {
    need(n, block);
    pos_ += n;
  }
  // Moves to buffer position `pos` (at most the size: the end is a valid position). [O(1)]
  void seek(uint64_t pos, const char* block) {
    if (pos > data_.size())
      fail("{} offset {}: truncated {} (position {} is past the {}-byte end)", where_,
           file_offset(), block, base_ + pos, base_ + data_.size());
    pos_ = pos;
  }
  template <typename T>
  T read(const char* block) {
    need(sizeof(T), block);
    T v;
    std::memcpy(&v, data_.data() + pos_, sizeof(T));  // little-endian host assumed (x86/ARM)
    pos_ += sizeof(T);
    return v;
  }
  uint8_t u8(const char* block) { return read<uint8_t>(block); }
  uint16_t u16(const char* block) { return read<uint16_t>(block); }
  uint32_t u32(const char* block) { return read<uint32_t>(block); }
  uint64_t u64(const char* block) { return read<uint64_t>(block); }
  float f32(const char* block) { return read<float>(block); }
  double f64(const char* block) { return read<double>(block); }
  // An unsigned little-endian integer of `n` bytes (0..8), as pickle and zip fields are. [O(n)]
  uint64_t uint_le(int n, const char* block) {
    need(static_cast<uint64_t>(n), block);
    uint64_t v = 0;
    for (int k = n - 1; k >= 0; --k) v = (v << 8) | static_cast<uint8_t>(data_[pos_ + static_cast<size_t>(k)]);
    pos_ += static_cast<size_t>(n);
    return v;
  }
  std::string_view bytes(uint64_t n, const char* block) {
    need(n, block);
    std::string_view s = data_.substr(pos_, n);
    pos_ += n;
    return s;
  }
  // The bytes up to the next `delim` (consumed, not returned), at most `max` of them. [O(max)]
  std::string_view until(char delim, size_t max, const char* block) {
    const std::string_view window = data_.substr(pos_, max + 1);
    const size_t end = window.find(delim);
    if (end == std::string_view::npos)
      error("{} is not terminated within {} bytes", block, max);
    std::string_view s = window.substr(0, end);
    pos_ += end + 1;
    return s;
  }
  // Error at the current offset: "WHERE offset N: MESSAGE".
  template <typename... Args>
  [[noreturn]] void error(fmt::format_string<Args...> f, Args&&... args) const {
    fail("{} offset {}: {}", where_, file_offset(), fmt::format(f, std::forward<Args>(args)...));
  }
  // Error at another file offset (the start of the record being checked).
  template <typename... Args>
  [[noreturn]] void error_at(uint64_t at, fmt::format_string<Args...> f, Args&&... args) const {
    fail("{} offset {}: {}", where_, at, fmt::format(f, std::forward<Args>(args)...));
  }

 private:
  std::string_view data_;
  std::string where_;
  uint64_t base_ = 0;
  size_t pos_ = 0;
};

}  // namespace treemesh
