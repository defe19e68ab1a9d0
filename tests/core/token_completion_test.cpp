// Completion's model-free half on real meshes: the forced prefix of a partial mesh is the
// start of the whole mesh's own sequence, bad partials are one clear error, and the join
// keeps the partial exactly and reports its seam.
#include <gtest/gtest.h>

#include "test_util.hpp"
#include "treemesh/error.hpp"
#include "treemesh/mesh/io.hpp"
#include "treemesh/mesh/quantize.hpp"
#include "treemesh/mesh/region.hpp"
#include "treemesh/token/completion.hpp"

namespace treemesh {
namespace {

Mesh on_grid(const QuantMesh& q, const std::vector<Face>& F) {
  Mesh m;
  for (const IVec3& v : q.V) m.V.push_back({dequantize_coord(v[0], q.bits), dequantize_coord(v[1], q.bits), dequantize_coord(v[2], q.bits)});
  m.F = F;
  return m;
}

// A target as a grid position (STOP and EOS as themselves), so that two sequences over
// differently numbered vertices compare.
std::vector<IVec3> as_positions(const std::vector<int32_t>& targets, const std::vector<IVec3>& V) {
  std::vector<IVec3> out;
  for (int32_t t : targets) out.push_back(t >= 0 ? V[size_t(t)] : IVec3{t, t, t});
  return out;
}

class CompletionPrefixOf : public ::testing::TestWithParam<std::string> {};

// The faces the first k steps of a mesh's training sequence emit, tokenized as a partial mesh,
// force exactly those k steps: a model trained on the whole mesh is then where it would be.
TEST_P(CompletionPrefixOf, APartialMadeOfTheFirstFacesForcesTheStartOfTheWholeSequence) {
  Mesh m = read_mesh(GetParam());
  normalize(m);
  const QuantMesh q = quantize_and_clean(m, 7);
  const DecoderSequence whole = to_training_sequence(to_decoder_sequence(encode_traversal(q)));
  // A cut can leave a vertex where two boundary fans meet (a bowtie): not tokenizable, as for
  // the reference's half-edge mesh, so the partial is refused. Every other cut must agree.
  int agreed = 0;
  for (double fraction : {0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8}) {
    // cut right after a target that completes a face (not a component's first two vertices)
    std::vector<size_t> faces_after;
    {
      TreeDecoder all;
      for (int32_t t : whole.targets) {
        all.push(t);
        faces_after.push_back(all.faces().size());
      }
    }
    int64_t k = int64_t(double(whole.size()) * fraction);
    while (k > 1 && faces_after[size_t(k) - 1] == faces_after[size_t(k) - 2]) --k;
    ASSERT_GT(k, 3);
    TreeDecoder dec;
    for (int64_t i = 0; i < k; ++i) ASSERT_TRUE(dec.push(whole.targets[size_t(i)])) << dec.error();
    const Mesh partial = test::faces_landing_on(m, 7, q.V, dec.faces());
    ForcedPrefix p;
    try {
      p = completion_prefix(partial, 7);
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find("non-manifold vertex"), std::string::npos) << e.what();
      continue;
    }
    ++agreed;
    EXPECT_EQ(p.faces(), int64_t(dec.faces().size()));
    ASSERT_EQ(p.sequence.size(), k) << "fraction " << fraction;
    const std::vector<int32_t> head(whole.targets.begin(), whole.targets.begin() + k);
    EXPECT_EQ(as_positions(p.sequence.targets, p.mesh.V), as_positions(head, q.V)) << "fraction " << fraction;
    // every grid vertex stands for an input vertex at that position
    for (size_t i = 0; i < p.mesh.V.size(); ++i)
      for (int c = 0; c < 3; ++c)
        EXPECT_EQ(quantize_coord(partial.V[size_t(p.input_vertex[i])][c], 7), p.mesh.V[i][c]);
  }
  EXPECT_GE(agreed, 3);
}

INSTANTIATE_TEST_SUITE_P(RealMeshes, CompletionPrefixOf,
                         ::testing::Values(test::shared_dir() + "/meshes/objaverse_nut.obj",
                                           test::real_game_meshes()[0], test::real_game_meshes()[2]));

TEST(CompletionPrefix, RefusesWhatCannotBeTokenizedWithOneLine) {
  // three faces on one edge: not manifold
  Mesh fan;
  fan.V = {{0, 0, 0}, {0.3, 0, 0}, {0, 0.3, 0}, {0, -0.3, 0.1}, {0.1, 0.1, 0.3}};
  fan.F = {{0, 1, 2}, {1, 0, 3}, {0, 1, 4}};
  try {
    completion_prefix(fan, 7);
    FAIL() << "a non-manifold partial was accepted";
  } catch (const Error& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("partial mesh:"), std::string::npos) << what;
    EXPECT_EQ(what.find('\n'), std::string::npos) << what;
  }
  EXPECT_THROW(completion_prefix(Mesh{}, 7), Error);
  Mesh sphere = uv_sphere(6, 8);
  EXPECT_THROW(completion_prefix(sphere, 7, /*max_faces=*/10), Error);
  EXPECT_NO_THROW(completion_prefix(sphere, 7, int64_t(sphere.F.size())));
}

TEST(JoinCompletion, KeepsThePartialExactlyAndReportsTheSeam) {
  // an open strip of a sphere as the partial; the "generated" mesh is the whole sphere on the
  // grid (the prefix's faces first, as generation leaves them), so the join closes every seam
  Mesh sphere = uv_sphere(6, 8);
  normalize(sphere);
  const QuantMesh whole = quantize_and_clean(sphere, 7);
  std::vector<uint8_t> top(whole.F.size(), 0);
  const Mesh grid = on_grid(whole, whole.F);
  for (size_t f = 0; f < whole.F.size(); ++f) top[f] = grid.V[whole.F[f][0]][2] > 0.05;
  Mesh partial = select_faces(grid, top, true);
  for (Vec3& v : partial.V) v[0] += 1e-4;  // off the grid cell centres: kept as given, not snapped
  const ForcedPrefix p = completion_prefix(partial, 7);
  QuantMesh generated = p.mesh;
  // the rest of the sphere in the prefix's vertex numbering (new vertices appended)
  std::vector<int32_t> id(whole.V.size(), -1);
  for (size_t i = 0; i < whole.V.size(); ++i)
    for (size_t j = 0; j < p.mesh.V.size(); ++j)
      if (p.mesh.V[j] == whole.V[i]) id[i] = int32_t(j);
  for (size_t i = 0; i < whole.V.size(); ++i)
    if (id[i] < 0) id[i] = int32_t(generated.V.size()), generated.V.push_back(whole.V[i]);
  for (size_t f = 0; f < whole.F.size(); ++f)
    if (!top[f]) generated.F.push_back({id[whole.F[f][0]], id[whole.F[f][1]], id[whole.F[f][2]]});
  generated.F.push_back(generated.F.back());  // a repeat is dropped
  const JoinedMesh j = join_completion(partial, p, generated, [](const Vec3& v) { return v; });
  ASSERT_GE(j.mesh.V.size(), partial.V.size());
  for (size_t v = 0; v < partial.V.size(); ++v) EXPECT_EQ(j.mesh.V[v], partial.V[v]);
  for (size_t f = 0; f < partial.F.size(); ++f) EXPECT_EQ(j.mesh.F[f], partial.F[f]);
  EXPECT_EQ(j.kept_faces, int64_t(partial.F.size()));
  EXPECT_EQ(j.new_faces, int64_t(whole.F.size() - partial.F.size()));
  EXPECT_EQ(j.dropped_faces, 1);
  EXPECT_GT(j.seam.open_edges, 0);
  EXPECT_EQ(j.seam.joined, j.seam.open_edges);
  EXPECT_EQ(j.seam.still_open, 0);
  EXPECT_TRUE(j.seam.manifold());

  // without the new faces every open edge stays open; a flipped new face is reported
  const SeamReport alone = seam_report(partial, partial.F.size());
  EXPECT_EQ(alone.still_open, j.seam.open_edges);
  Mesh flipped = j.mesh;
  for (size_t f = partial.F.size(); f < flipped.F.size(); ++f) std::swap(flipped.F[f][1], flipped.F[f][2]);
  const SeamReport bad = seam_report(flipped, partial.F.size());
  EXPECT_EQ(bad.misoriented, j.seam.open_edges);
  EXPECT_FALSE(bad.manifold());
}

TEST(Region, FaceListsBoxesAndSelection) {
  EXPECT_EQ(faces_from_list("0-2,5", 6), (std::vector<uint8_t>{1, 1, 1, 0, 0, 1}));
  for (const char* bad : {"", "1,,2", "a", "3-1", "6", "-1", "1-"}) EXPECT_THROW(faces_from_list(bad, 6), Error) << bad;
  Mesh strip = open_strip(4);
  const std::vector<uint8_t> in = faces_in_box(strip, {-1e9, -1e9, -1e9}, {1e9, 1e9, 1e9});
  EXPECT_EQ(in, std::vector<uint8_t>(strip.F.size(), 1));
  std::vector<int32_t> remap;
  const Mesh firsts = select_faces(strip, faces_from_list("0-1", int64_t(strip.F.size())), true, &remap);
  EXPECT_EQ(firsts.F.size(), 2u);
  for (size_t v = 0; v < strip.V.size(); ++v) {
    if (remap[v] >= 0) {
      EXPECT_EQ(firsts.V[size_t(remap[v])], strip.V[v]);
    }
  }
}

}  // namespace
}  // namespace treemesh
