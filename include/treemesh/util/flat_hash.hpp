#pragma once
// Open-addressing hash map from 64-bit keys to 32-bit values, for the hot loops of
// cleaning and decoding (std::unordered_* allocates a node per entry). Keys must not be
// kEmpty. Grows at 50% load; insert and find are O(1) expected.
#include <cstdint>
#include <utility>
#include <vector>

namespace treemesh {

class FlatHashMap64 {
 public:
  static constexpr uint64_t kEmpty = ~0ull;

  explicit FlatHashMap64(size_t expected = 16) { rehash(expected * 2 + 16); }

  // Inserts key -> value unless key is present. Returns (stored value, inserted).
  std::pair<int32_t, bool> emplace(uint64_t key, int32_t value) {
    if ((size_ + 1) * 2 > keys_.size()) rehash(keys_.size() * 2);
    size_t i = slot(key);
    while (keys_[i] != kEmpty) {
      if (keys_[i] == key) return {values_[i], false};
      i = (i + 1) & mask_;
    }
    keys_[i] = key;
    values_[i] = value;
    ++size_;
    return {value, true};
  }
  bool insert(uint64_t key) { return emplace(key, 0).second; }
  bool contains(uint64_t key) const {
    for (size_t i = slot(key); keys_[i] != kEmpty; i = (i + 1) & mask_)
      if (keys_[i] == key) return true;
    return false;
  }
  size_t size() const { return size_; }
  void clear() {
    std::fill(keys_.begin(), keys_.end(), kEmpty);
    size_ = 0;
  }

 private:
  std::vector<uint64_t> keys_;
  std::vector<int32_t> values_;
  size_t mask_ = 0, size_ = 0;

  size_t slot(uint64_t k) const { return static_cast<size_t>((k * 0x9E3779B97F4A7C15ull) >> 20) & mask_; }
  void rehash(size_t want) {
    size_t cap = 16;
    while (cap < want) cap <<= 1;
    std::vector<uint64_t> old_k = std::move(keys_);
    std::vector<int32_t> old_v = std::move(values_);
    keys_.assign(cap, kEmpty);
    values_.assign(cap, 0);
    mask_ = cap - 1;
    size_ = 0;
    for (size_t i = 0; i < old_k.size(); ++i)
      if (old_k[i] != kEmpty) emplace(old_k[i], old_v[i]);
  }
};

// The key of a face that is the same for its three rotations (same cyclic order) and
// differs for the reversed face. Indices must be < 2^21. [O(1)]
inline uint64_t cyclic_face_key(int32_t a, int32_t b, int32_t c) {
  if (b < a && b < c) std::swap(a, b), std::swap(b, c);       // rotate left: (b, c, a)
  else if (c < a && c < b) std::swap(b, c), std::swap(a, b);  // rotate right: (c, a, b)
  return (static_cast<uint64_t>(static_cast<uint32_t>(a)) << 42) |
         (static_cast<uint64_t>(static_cast<uint32_t>(b)) << 21) | static_cast<uint64_t>(static_cast<uint32_t>(c));
}

}  // namespace treemesh
