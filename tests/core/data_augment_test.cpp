// Training augmentation (spec section 6) and on-the-fly sample preparation, on real meshes.
#include <cmath>

#include <gtest/gtest.h>

#include "treemesh/data/augment.hpp"
#include "treemesh/data/training_sample.hpp"
#include "treemesh/error.hpp"
#include "treemesh/mesh/io.hpp"
#include "test_util.hpp"

namespace treemesh {
namespace {

const std::string kNut = treemesh::test::fixtures_dir() + "/../../examples/objaverse_nut.obj";
const std::string kTire = treemesh::test::fixtures_dir() + "/dataset/real/stk_tire.spm";

TEST(Augment, DrawsFollowTheSpec) {
  std::mt19937_64 rng(1);
  AugmentOptions o;
  int upright = 0, about_x = 0;
  const int n = 20000;
  for (int i = 0; i < n; ++i) {
    AugmentDraw d = draw_augmentation(o, rng);
    for (double s : d.scale) {
      EXPECT_GE(s, 0.75);
      EXPECT_LE(s, 0.95);
    }
    if (d.upright_axis >= 0) {
      ++upright;
      about_x += d.upright_axis == 0;
      EXPECT_NEAR(std::abs(d.upright_angle), M_PI / 2, 1e-12);
    }
    EXPECT_GE(d.z_angle, 0);
    EXPECT_LT(d.z_angle, 2 * M_PI);
  }
  EXPECT_NEAR(double(upright) / n, 0.3, 0.02);
  EXPECT_NEAR(double(about_x) / upright, 0.5, 0.03);
}

TEST(Augment, ResultIsNormalizedAndClipped) {
  Mesh m = read_mesh(kNut);
  std::mt19937_64 rng(5);
  for (int t = 0; t < 20; ++t) {
    Mesh a = m;
    apply_augmentation(a, draw_augmentation({}, rng));
    double lo[3] = {1e9, 1e9, 1e9}, hi[3] = {-1e9, -1e9, -1e9};
    for (auto& v : a.V)
      for (int k = 0; k < 3; ++k) {
        EXPECT_GE(v[k], -0.5);
        EXPECT_LE(v[k], 0.5);
        lo[k] = std::min(lo[k], v[k]), hi[k] = std::max(hi[k], v[k]);
      }
    double d2 = 0;
    for (int k = 0; k < 3; ++k) d2 += (hi[k] - lo[k]) * (hi[k] - lo[k]);
    // diagonal 1, or 0.97 when the shrink step applied (clipping may cut a little more)
    EXPECT_LE(std::sqrt(d2), 1.0 + 1e-9);
    EXPECT_GE(std::sqrt(d2), 0.9);
  }
}

TEST(Augment, NoDrawIsPlainNormalization) {
  Mesh m = read_mesh(kNut);
  for (auto& v : m.V) v = {v[0] * 3 + 1, v[1] * 3 - 2, v[2] * 3};
  Mesh a = m;
  apply_augmentation(a, AugmentDraw{});
  double lo = 1e9, hi = -1e9;
  for (auto& v : a.V) lo = std::min(lo, v[2]), hi = std::max(hi, v[2]);
  EXPECT_NEAR(lo + hi, 0, 1e-9);  // centered: no rotation moved the bounding box
}

TEST(TrainingSample, DeterministicPerSeedAndTokenizable) {
  auto src = make_file_source({kTire});
  SampleOptions o;
  o.points = 512;
  PreparedSample a = prepare_sample(src->load(0), o, 42), b = prepare_sample(src->load(0), o, 42),
                 c = prepare_sample(src->load(0), o, 43);
  EXPECT_EQ(a.sequence.targets, b.sequence.targets);
  EXPECT_EQ(a.points, b.points);
  EXPECT_NE(a.points, c.points);
  EXPECT_EQ(a.points.size(), 512u);
  EXPECT_TRUE(a.augmented);
  EXPECT_TRUE(decode_sequence(a.sequence, int32_t(a.vertices.size())).ok());
  EXPECT_EQ(a.sequence.targets.back(), kEos);
  for (auto& p : a.points)
    for (float x : p) EXPECT_LE(std::abs(x), 0.52f);
}

TEST(TrainingSample, TooManyFacesIsAnError) {
  auto src = make_file_source({kNut});
  SampleOptions o;
  o.points = 64;
  o.max_faces = 100;
  try {
    prepare_sample(src->load(0), o, 1);
    FAIL() << "expected an error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("limit 100"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace treemesh
