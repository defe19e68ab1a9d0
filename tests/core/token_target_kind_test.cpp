// Target kinds: a hand-made sequence with every kind, real meshes (each vertex is new exactly
// once), and garbage targets refused.
#include <gtest/gtest.h>

#include <map>

#include "test_util.hpp"
#include "treemesh/error.hpp"
#include "treemesh/mesh/io.hpp"
#include "treemesh/mesh/quantize.hpp"
#include "treemesh/token/target_kind.hpp"

using namespace treemesh;

TEST(TargetKind, HandMadeSequenceHasEveryKind) {
  DecoderSequence s;
  s.inputs = {{-1, -1}, {0, -1}, {0, 1}, {1, 2}, {2, 0}, {2, 3}, {-1, -1}};
  s.targets = {0, 1, 2, 3, 0, kStop, kEos};
  auto k = target_kinds(s);
  std::vector<TargetKind> want = {TargetKind::New,  TargetKind::New,  TargetKind::New, TargetKind::New,
                                  TargetKind::Copy, TargetKind::Stop, TargetKind::Eos};
  EXPECT_EQ(k, want);
  EXPECT_STREQ(target_kind_name(TargetKind::Copy), "copy");
}

TEST(TargetKind, RealMeshesPlaceEachVertexOnce) {
  for (const char* name : {"objaverse_nut.obj", "objaverse_pig.obj"}) {
    Mesh m = read_mesh(test::shared_dir() + "/meshes/" + name);
    normalize(m, NormalizeMode::Training);
    QuantMesh q = quantize_and_clean(m, 9);  // both tokenize at 9 bits (token_roundtrip_test)
    DecoderSequence s = to_training_sequence(to_decoder_sequence(encode_traversal(q)));
    std::map<TargetKind, int64_t> count;
    std::map<int32_t, int64_t> new_per_vertex;
    auto kinds = target_kinds(s);
    ASSERT_EQ(kinds.size(), s.targets.size());
    for (size_t n = 0; n < kinds.size(); ++n) {
      ++count[kinds[n]];
      if (kinds[n] == TargetKind::New) ++new_per_vertex[s.targets[n]];
    }
    EXPECT_EQ(count[TargetKind::Eos], 1) << name;
    EXPECT_EQ(int64_t(new_per_vertex.size()), int64_t(q.V.size())) << name;
    for (auto& [v, c] : new_per_vertex) EXPECT_EQ(c, 1) << name << " vertex " << v;
    // a closed manifold mesh reuses vertices: most faces close on known ones
    EXPECT_GT(count[TargetKind::Copy], 0) << name;
    EXPECT_GT(count[TargetKind::Stop], 0) << name;
  }
}

TEST(TargetKind, GarbageIsRefused) {
  DecoderSequence s;
  s.inputs = {{-1, -1}, {0, -1}};
  s.targets = {0, -7};
  EXPECT_THROW(target_kinds(s), Error);
  s.targets = {0};
  EXPECT_THROW(target_kinds(s), Error);
  s.inputs = {{-5, -1}};
  EXPECT_THROW(target_kinds(s), Error);
}
