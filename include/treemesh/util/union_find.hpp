#pragma once
// Disjoint sets over 0..n-1 with path halving and union by size: the one union-find of the
// mesh library (edge-connected components, corner fans at a vertex).
#include <cstdint>
#include <numeric>
#include <utility>
#include <vector>

namespace treemesh {

class UnionFind {
 public:
  // n singleton sets, n < 2^31. [O(n)]
  explicit UnionFind(size_t n) : parent_(n), size_(n, 1), sets_(static_cast<int64_t>(n)) {
    std::iota(parent_.begin(), parent_.end(), int32_t{0});
  }

  // Representative of x's set; x in [0, n). [O(alpha(n)) amortized]
  int32_t find(int32_t x) {
    while (parent_[x] != x) x = parent_[x] = parent_[parent_[x]];
    return x;
  }

  // Joins the sets of a and b; returns false when they were already one. [O(alpha(n))]
  bool unite(int32_t a, int32_t b) {
    a = find(a);
    b = find(b);
    if (a == b) return false;
    if (size_[a] < size_[b]) std::swap(a, b);
    parent_[b] = a;
    size_[a] += size_[b];
    --sets_;
    return true;
  }

  // Number of disjoint sets. [O(1)]
  int64_t sets() const { return sets_; }

 private:
  std::vector<int32_t> parent_, size_;
  int64_t sets_;
};

}  // namespace treemesh
