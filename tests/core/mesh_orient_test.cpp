// fix_winding / fix_inversion / fix_normals (orient.hpp) on generated and real meshes.
#include <gtest/gtest.h>

#include <cmath>
#include <map>
#include <random>

#include "test_util.hpp"
#include "treemesh/mesh/io.hpp"
#include "treemesh/mesh/orient.hpp"

namespace treemesh {
namespace {

// Every edge used by exactly two faces is run once in each direction.
bool consistently_wound(const Mesh& m) {
  std::map<std::pair<int32_t, int32_t>, int> directed;
  for (const Face& f : m.F)
    for (int c = 0; c < 3; ++c) ++directed[{f[c], f[(c + 1) % 3]}];
  for (auto& [e, n] : directed)
    if (n > 1) return false;
  return true;
}

Mesh with_random_flips(Mesh m, uint32_t seed, int64_t* flipped) {
  std::mt19937 rng(seed);
  *flipped = 0;
  for (Face& f : m.F)
    if (rng() % 3 == 0) std::swap(f[1], f[2]), ++*flipped;
  return m;
}

TEST(MeshOrient, ConsistentClosedMeshIsLeftAlone) {
  Mesh s = uv_sphere(12, 16);
  validate(s);
  const Mesh before = s;
  OrientReport r = fix_normals(s);
  EXPECT_EQ(r.flipped, 0);
  EXPECT_FALSE(r.inverted);
  EXPECT_EQ(s.F, before.F);
  EXPECT_GT(signed_volume(s), 0);
}

TEST(MeshOrient, RandomFlipsOnASphereAreUndoneExactly) {
  const Mesh original = uv_sphere(12, 16);
  for (uint32_t seed : {1u, 2u, 3u}) {
    int64_t n = 0;
    Mesh m = with_random_flips(original, seed, &n);
    ASSERT_GT(n, 0);
    EXPECT_FALSE(consistently_wound(m));
    fix_normals(m);
    validate(m);
    EXPECT_EQ(m.F, original.F) << "seed " << seed;  // winding made consistent, then outward
  }
}

TEST(MeshOrient, InsideOutMeshIsInverted) {
  Mesh m = torus(10, 14);
  const double v = signed_volume(m);
  // torus volume 2 pi^2 R r^2, less for the coarse polygon cross-section
  const double exact = 2 * M_PI * M_PI * 0.35 * 0.12 * 0.12;
  EXPECT_GT(v, 0.85 * exact);
  EXPECT_LT(v, exact);
  for (Face& f : m.F) std::swap(f[0], f[1]);
  EXPECT_NEAR(signed_volume(m), -v, 1e-12);
  OrientReport r = fix_normals(m);
  EXPECT_EQ(r.flipped, 0);
  EXPECT_TRUE(r.inverted);
  EXPECT_NEAR(signed_volume(m), v, 1e-12);
}

TEST(MeshOrient, OpenGridAndTwoPatchesBecomeConsistent) {
  Mesh m = concat(grid_mesh(6, 5), open_strip(9), 2.0);
  int64_t n = 0;
  m = with_random_flips(m, 7, &n);
  ASSERT_GT(n, 0);
  fix_winding(m);
  validate(m);
  EXPECT_TRUE(consistently_wound(m));
}

TEST(MeshOrient, EdgesOfThreeFacesAreNotCrossed) {
  // a fin: three triangles on the edge (0, 1); the third face's winding cannot be
  // inferred across a non-manifold edge, so nothing is flipped and nothing breaks
  Mesh m;
  m.V = {{0, 0, 0}, {1, 0, 0}, {0.5, 1, 0}, {0.5, -1, 0}, {0.5, 0, 1}};
  m.F = {{0, 1, 2}, {1, 0, 3}, {0, 1, 4}};
  EXPECT_EQ(fix_winding(m), 0);
  validate(m);
  Mesh empty;
  EXPECT_EQ(fix_normals(empty).flipped, 0);
}

// The two policies differ in which winding a patch keeps and in what they refuse.
TEST(MeshOrient, PoliciesKeepTheLowestFaceOrTheMajority) {
  const Mesh sphere = uv_sphere(12, 16);
  Mesh lowest = sphere, majority = sphere;
  std::swap(lowest.F[0][1], lowest.F[0][2]);
  std::swap(majority.F[0][1], majority.F[0][2]);
  const int64_t nf = int64_t(sphere.F.size());
  EXPECT_EQ(fix_winding(lowest, WindingPolicy::Trimesh), nf - 1);  // all but face 0 flipped
  EXPECT_TRUE(consistently_wound(lowest));
  EXPECT_LT(signed_volume(lowest), 0);
  EXPECT_EQ(fix_winding(majority, WindingPolicy::MajorityOrRefuse), 1);
  EXPECT_EQ(majority.F, sphere.F);
}

TEST(MeshOrient, MajorityRefusesFinsAndMoebiusStrips) {
  Mesh fin;
  fin.V = {{0, 0, 0}, {1, 0, 0}, {0.5, 1, 0}, {0.5, -1, 0}, {0.5, 0, 1}};
  fin.F = {{0, 1, 2}, {0, 3, 1}, {1, 0, 4}};  // face 2 is wound against face 0
  const Mesh before = fin;
  EXPECT_EQ(fix_winding(fin, WindingPolicy::MajorityOrRefuse), -1);
  EXPECT_EQ(fin.F, before.F);
  // a Moebius strip of 8 quads: no winding agrees across every edge
  Mesh strip;
  const int n = 8;
  for (int i = 0; i < n; ++i) {
    const double t = 2 * M_PI * i / n;
    for (double w : {-0.2, 0.2})
      strip.V.push_back({(1 + w * std::cos(t / 2)) * std::cos(t), (1 + w * std::cos(t / 2)) * std::sin(t), w * std::sin(t / 2)});
  }
  for (int i = 0; i < n; ++i) {
    int a = 2 * i, b = 2 * i + 1, c = 2 * ((i + 1) % n), d = c + 1;
    if (i == n - 1) std::swap(c, d);  // the half twist
    strip.F.push_back({a, c, b});
    strip.F.push_back({b, c, d});
  }
  Mesh trimesh = strip;
  EXPECT_EQ(fix_winding(strip, WindingPolicy::MajorityOrRefuse), -1);
  EXPECT_GE(fix_winding(trimesh, WindingPolicy::Trimesh), 0);  // some winding, no refusal
}

TEST(MeshOrient, RealMeshIsAlreadyConsistent) {
  Mesh nut = read_mesh(test::shared_dir() + "/meshes/objaverse_nut.obj");
  const Mesh before = nut;
  OrientReport r = fix_normals(nut);
  EXPECT_EQ(r.flipped, 0);
  EXPECT_EQ(nut.F.size(), before.F.size());
  int64_t n = 0;
  Mesh scrambled = with_random_flips(before, 11, &n);
  fix_normals(scrambled);
  EXPECT_EQ(scrambled.F, nut.F);
}

}  // namespace
}  // namespace treemesh
