// The reference tokenizer's exact output (../shared/golden) must be reproduced from the
// golden vertices and faces after shuffling the order of vertices and of faces.
#include <gtest/gtest.h>

#include <algorithm>
#include <nlohmann/json.hpp>
#include <numeric>
#include <random>

#include "test_util.hpp"
#include "treemesh/mesh/io.hpp"
#include "treemesh/mesh/quantize.hpp"
#include "treemesh/token/sequence_file.hpp"
#include "treemesh/token/tree_sequence.hpp"

using namespace treemesh;

namespace {

SequenceFile load_golden(const std::string& name) {
  return read_sequence_file(test::shared_dir() + "/golden/official_sequence_" + name + ".json");
}

QuantMesh shuffled(const QuantMesh& m, uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::vector<int32_t> perm(m.V.size());
  std::iota(perm.begin(), perm.end(), 0);
  std::shuffle(perm.begin(), perm.end(), rng);
  QuantMesh s;
  s.bits = m.bits;
  s.V.resize(m.V.size());
  for (size_t i = 0; i < m.V.size(); ++i) s.V[perm[i]] = m.V[i];
  for (Face f : m.F) s.F.push_back({perm[f[0]], perm[f[1]], perm[f[2]]});
  std::shuffle(s.F.begin(), s.F.end(), rng);
  return s;
}

void expect_same_traversal(const Traversal& got, const Traversal& want) {
  ASSERT_EQ(got.components.size(), want.components.size());
  for (size_t c = 0; c < want.components.size(); ++c) {
    const auto &g = got.components[c], &w = want.components[c];
    ASSERT_EQ(g.targets.size(), w.targets.size()) << "component " << c;
    for (size_t i = 0; i < w.targets.size(); ++i) {
      ASSERT_EQ(g.inputs[i], w.inputs[i]) << "component " << c << " step " << i;
      ASSERT_EQ(g.targets[i], w.targets[i]) << "component " << c << " step " << i;
    }
  }
}

class Golden : public ::testing::TestWithParam<std::string> {};

TEST_P(Golden, ReproducesReferenceTraversalFromShuffledMesh) {
  const SequenceFile g = load_golden(GetParam());
  for (uint64_t seed : {1u, 2u, 3u}) {
    CleanReport rep;
    QuantMesh q = clean_and_sort(shuffled(g.mesh, seed), &rep);
    EXPECT_EQ(rep.merged_vertices + rep.degenerate_faces + rep.duplicate_faces, 0);
    ASSERT_EQ(q.V, g.mesh.V) << "vertex sort differs";
    Traversal t = encode_traversal(q);
    EXPECT_EQ(t.size(), 2 * static_cast<int64_t>(g.mesh.F.size()) + 2 * static_cast<int64_t>(g.traversal.components.size()));
    expect_same_traversal(t, g.traversal);
  }
}

TEST_P(Golden, DecodesBackToTheSameOrientedFaces) {
  const SequenceFile g = load_golden(GetParam());
  DecodeResult r = decode_traversal(g.traversal, static_cast<int32_t>(g.mesh.V.size()));
  ASSERT_TRUE(r.ok()) << r.problems[0];
  auto canon = [](std::vector<Face> fs) {
    for (Face& f : fs) std::rotate(f.begin(), std::min_element(f.begin(), f.end()), f.end());
    std::sort(fs.begin(), fs.end());
    return fs;
  };
  EXPECT_EQ(canon(r.faces), canon(g.mesh.F));
}

TEST_P(Golden, ObjFileOfTheSameAssetTokenizesAt9Bits) {
  // The golden sequences were made from augmented copies, so the OBJ does not give the
  // same sequence; it must give a valid one with the golden face count at 9 bits.
  const SequenceFile g = load_golden(GetParam());
  Mesh m = read_mesh(test::shared_dir() + "/meshes/objaverse_" + GetParam() + ".obj");
  normalize(m, NormalizeMode::Training);
  QuantMesh q = quantize_and_clean(m, 9);
  EXPECT_NEAR(double(q.F.size()), double(g.mesh.F.size()), 0.02 * g.mesh.F.size());
  Traversal t = encode_traversal(q);
  EXPECT_EQ(t.num_faces(), static_cast<int64_t>(q.F.size()));
  EXPECT_EQ(t.size(), 2 * t.num_faces() + 2 * static_cast<int64_t>(t.components.size()));
}

INSTANTIATE_TEST_SUITE_P(Shared, Golden, ::testing::Values("nut", "pig"));

}  // namespace
