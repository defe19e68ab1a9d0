// UnionFind (union_find.hpp) against a brute-force relabelling.
#include <gtest/gtest.h>

#include <random>

#include "treemesh/util/union_find.hpp"

namespace treemesh {
namespace {

TEST(UtilUnionFind, MatchesRelabelling) {
  const int n = 200;
  UnionFind uf(n);
  std::vector<int> label(n);
  for (int i = 0; i < n; ++i) label[i] = i;
  std::mt19937 rng(1);
  for (int step = 0; step < 150; ++step) {
    int a = int(rng() % n), b = int(rng() % n);
    const bool joined = label[a] != label[b];
    EXPECT_EQ(uf.unite(a, b), joined);
    const int from = label[b], to = label[a];
    for (int& l : label)
      if (l == from) l = to;
    std::vector<char> seen(n, 0);
    int sets = 0;
    for (int l : label) sets += !seen[l], seen[l] = 1;
    ASSERT_EQ(uf.sets(), sets);
  }
  for (int a = 0; a < n; ++a)
    for (int b = 0; b < n; b += 7) EXPECT_EQ(uf.find(a) == uf.find(b), label[a] == label[b]);
  EXPECT_EQ(UnionFind(0).sets(), 0);
}

}  // namespace
}  // namespace treemesh
