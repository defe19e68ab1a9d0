#pragma once
// ByteReader: a bounds-checked little-endian cursor over a byte buffer, for the binary game
// mesh formats. Every read checks the remaining length first, so hostile input ends in a
// treemesh::Error "WHERE offset N: truncated BLOCK (needs K bytes, M left)" and never
// reads out of bounds.
#include <cstdint>
#include <cstring>
#include <string>
#include <string_view>

#include "treemesh/error.hpp"

namespace treemesh {

class ByteReader {
 public:
  // `where` names the input in errors (usually the file path). The buffer must outlive us.
  ByteReader(std::string_view bytes, std::string where)
      : data_(bytes), where_(std::move(where)) {}

  size_t offset() const { return pos_; }
  size_t size() const { return data_.size(); }
  size_t remaining() const { return data_.size() - pos_; }
  const std::string& where() const { return where_; }

  // Throws unless `n` bytes remain; `block` names what is being read. [O(1)]
  void need(uint64_t n, const char* block) const {
    if (n > remaining())
      fail("{} offset {}: truncated {} (needs {} bytes, {} left)", where_, pos_, block, n,
           remaining());
  }
  // Throws unless `count` items of `item_size` bytes remain, guarding the multiplication. [O(1)]
  void need_array(uint64_t count, uint64_t item_size, const char* block) const {
    if (item_size != 0 && count > remaining() / item_size)
      fail("{} offset {}: truncated {} ({} items of {} bytes, {} bytes left)", where_, pos_,
           block, count, item_size, remaining());
  }
  void skip(uint64_t n, const char* block) {
    need(n, block);
    pos_ += n;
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
  float f32(const char* block) { return read<float>(block); }
  std::string_view bytes(uint64_t n, const char* block) {
    need(n, block);
    std::string_view s = data_.substr(pos_, n);
    pos_ += n;
    return s;
  }
  // Error at the current offset: "WHERE offset N: MESSAGE".
  template <typename... Args>
  [[noreturn]] void error(fmt::format_string<Args...> f, Args&&... args) const {
    fail("{} offset {}: {}", where_, pos_, fmt::format(f, std::forward<Args>(args)...));
  }

 private:
  std::string_view data_;
  std::string where_;
  size_t pos_ = 0;
};

}  // namespace treemesh
