#pragma once
// Appending fixed-size values to a byte string in the machine's (little-endian) order, for
// the binary writers (sequence files, shards, weights, game formats, PLY/GLB). [O(1)]
#include <cstring>
#include <string>

namespace treemesh {

template <typename T>
inline void put(std::string& s, T v) {
  char b[sizeof(T)];
  std::memcpy(b, &v, sizeof(T));
  s.append(b, sizeof(T));
}

}  // namespace treemesh
