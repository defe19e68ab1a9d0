#pragma once
// Disjoint sets with path halving and union by size (eval-internal helper).
#include <cstdint>
#include <numeric>
#include <vector>

namespace treemesh::eval::detail {

class UnionFind {
 public:
  explicit UnionFind(size_t n) : parent_(n), size_(n, 1) { std::iota(parent_.begin(), parent_.end(), 0); }
  // [O(alpha(n)) amortized]
  int64_t find(int64_t x) {
    while (parent_[x] != x) x = parent_[x] = parent_[parent_[x]];
    return x;
  }
  void unite(int64_t a, int64_t b) {
    a = find(a);
    b = find(b);
    if (a == b) return;
    if (size_[a] < size_[b]) std::swap(a, b);
    parent_[b] = a;
    size_[a] += size_[b];
  }

 private:
  std::vector<int64_t> parent_, size_;
};

}  // namespace treemesh::eval::detail
