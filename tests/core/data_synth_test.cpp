// The synthetic families: every draw closed, manifold, outward, clean at 7 bits and
// tokenizable; a pure function of (family, seed); the held-out range kept out of training.
#include <gtest/gtest.h>

#include <set>

#include "treemesh/data/synth.hpp"
#include "treemesh/error.hpp"
#include "treemesh/eval/mesh_stats.hpp"
#include "treemesh/mesh/orient.hpp"

namespace treemesh {
namespace {

TEST(Synth, EveryFamilyDrawsValidMeshes) {
  for (SynthFamily f : synth_families()) {
    std::set<int64_t> face_counts;
    int retried = 0;
    for (uint64_t seed = 0; seed < 40; ++seed) {
      SynthInfo info;
      const Mesh m = synth_mesh(f, seed, &info);
      ASSERT_EQ(synth_check(m), "") << synth_family_name(f) << " seed " << seed;
      const eval::MeshStats st = eval::compute_mesh_stats(m);
      EXPECT_TRUE(st.watertight && st.oriented) << synth_family_name(f) << " seed " << seed;
      EXPECT_GT(signed_volume(m), 0) << synth_family_name(f) << " seed " << seed;
      EXPECT_LE(int64_t(m.F.size()), kSynthMaxFaces);
      if (f == SynthFamily::Scene) {
        EXPECT_GE(info.parts, 2) << "seed " << seed;
        EXPECT_LE(info.parts, 4) << "seed " << seed;
      } else {
        EXPECT_EQ(info.parts, 1) << synth_family_name(f) << " seed " << seed;
      }
      face_counts.insert(int64_t(m.F.size()));
      retried += info.attempts > 1;
    }
    // A family is a family, not one mesh: where it has a segment count, its draws differ in
    // faces (boxes, bevelled boxes and the beams have one topology each).
    const bool one_topology = f == SynthFamily::Box || f == SynthFamily::BevelBox || f == SynthFamily::LBeam ||
                              f == SynthFamily::TBeam || f == SynthFamily::UChannel;
    if (!one_topology) {
      EXPECT_GT(face_counts.size(), 2u) << synth_family_name(f);
    }
    EXPECT_LT(retried, 20) << synth_family_name(f) << ": most draws fail the checks";
  }
}

TEST(Synth, KnownShapesHaveTheirArtistFaceCounts) {
  EXPECT_EQ(synth_mesh(SynthFamily::Box, 3).F.size(), 12u);
  EXPECT_EQ(synth_mesh(SynthFamily::BevelBox, 3).F.size(), 44u);  // 6 faces, 12 bevels, 8 corners
  const size_t ico = synth_mesh(SynthFamily::IcoSphere, 5).F.size();
  EXPECT_TRUE(ico == 20 || ico == 80 || ico == 320) << ico;
  const Mesh nut = synth_mesh(SynthFamily::HexNut, 7);
  const eval::MeshStats st = eval::compute_mesh_stats(nut);
  EXPECT_EQ(st.components, 1);
  // genus 1: V - E + F = 0
  EXPECT_EQ(st.vertices - int64_t(nut.F.size()) * 3 / 2 + int64_t(nut.F.size()), 0);
}

TEST(Synth, SameSeedSameMeshOtherSeedOtherMesh) {
  for (SynthFamily f : {SynthFamily::Voxels, SynthFamily::Scene, SynthFamily::Torus}) {
    const Mesh a = synth_mesh(f, 11), b = synth_mesh(f, 11), c = synth_mesh(f, 12);
    EXPECT_EQ(a.F, b.F);
    EXPECT_EQ(a.V, b.V);
    EXPECT_NE(a.V, c.V);
  }
}

TEST(Synth, HeldOutSeedsNeverReachTraining) {
  const auto fams = parse_synth_families("box,torus");
  auto train = make_synth_source(fams, 0, 1000);
  for (int64_t i = 0; i < train->size(); i += 97) EXPECT_EQ(train->name(i).find("1099511627776"), std::string::npos);
  EXPECT_EQ(train->name(0), "synth:box:0");
  EXPECT_EQ(train->name(3), "synth:torus:1");
  // A training range that runs into the held-out seeds is refused, not silently overlapped.
  EXPECT_THROW(make_synth_source(fams, kSynthHeldOutSeed - 10, 100), Error);
  auto held = make_synth_source(fams, kSynthHeldOutSeed, 10);
  EXPECT_EQ(held->name(1), "synth:torus:1099511627776");
  EXPECT_TRUE(synth_seed_is_held_out(kSynthHeldOutSeed));
  EXPECT_FALSE(synth_seed_is_held_out(kSynthHeldOutSeed - 1));
}

TEST(Synth, FamilyListsAreParsedStrictly) {
  EXPECT_EQ(parse_synth_families("all").size(), synth_families().size());
  EXPECT_EQ(parse_synth_families("box,prism,box").size(), 2u);
  try {
    parse_synth_families("box,sphere");
    FAIL() << "no error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("unknown family 'sphere'"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("uv-sphere"), std::string::npos) << e.what();
  }
  EXPECT_THROW(parse_synth_families(","), Error);
}

}  // namespace
}  // namespace treemesh
