// decode(encode(m)) gives the same faces with the same orientation, on real and generated
// meshes; the decoder rebuilds every input from the targets alone.
#include <gtest/gtest.h>

#include <algorithm>
#include <filesystem>

#include "test_util.hpp"
#include "treemesh/data/synth.hpp"
#include "treemesh/error.hpp"
#include "treemesh/mesh/halfedge.hpp"
#include "treemesh/mesh/io.hpp"
#include "treemesh/mesh/quantize.hpp"
#include "treemesh/token/tree_sequence.hpp"

using namespace treemesh;

namespace {

std::vector<Face> canon(std::vector<Face> fs) {
  for (Face& f : fs) std::rotate(f.begin(), std::min_element(f.begin(), f.end()), f.end());
  std::sort(fs.begin(), fs.end());
  return fs;
}

// Checks the round trip; returns false when the mesh is not tokenizable at `bits`.
bool check_round_trip(const Mesh& mesh, int bits, const std::string& what) {
  Mesh m = mesh;
  normalize(m, NormalizeMode::Training);
  QuantMesh q = quantize_and_clean(m, bits);
  if (q.F.empty()) return false;  // nothing left after cleaning
  if (!analyze_topology(q).tokenizable()) {
    EXPECT_THROW(encode_traversal(q), Error) << what;
    return false;
  }
  Traversal t = encode_traversal(q);
  EXPECT_EQ(t.num_faces(), static_cast<int64_t>(q.F.size())) << what;
  EXPECT_EQ(t.size(), 2 * t.num_faces() + 2 * static_cast<int64_t>(t.components.size())) << what;
  DecoderSequence s = to_decoder_sequence(t);
  EXPECT_EQ(s.size(), t.size() + 2 * static_cast<int64_t>(t.components.size()) + 1);
  // Targets alone (inputs rebuilt) and the full sequence (inputs checked) both decode.
  for (DecodeResult r : {decode_targets(s.targets, static_cast<int32_t>(q.V.size())),
                         decode_sequence(s, static_cast<int32_t>(q.V.size()))}) {
    EXPECT_TRUE(r.ok()) << what << ": " << (r.problems.empty() ? "" : r.problems[0]);
    EXPECT_EQ(canon(r.faces), canon(q.F)) << what;
  }
  // The training sequence ends with EOS right after the last face.
  DecoderSequence tr = to_training_sequence(s);
  DecodeResult r = decode_sequence(tr, static_cast<int32_t>(q.V.size()));
  EXPECT_TRUE(r.ok()) << what;
  EXPECT_EQ(canon(r.faces), canon(q.F)) << what;
  return true;
}

TEST(RoundTrip, SharedObjaverseMeshes) {
  for (const char* name : {"objaverse_nut.obj", "objaverse_pig.obj"})
    for (int bits : {7, 9})
      if (!check_round_trip(read_mesh(test::shared_dir() + "/meshes/" + name), bits, name)) {
        EXPECT_EQ(bits, 7) << name << " must be tokenizable at 9 bits";
      }
}

TEST(RoundTrip, SharedDenseTextTo3DMeshesAt10Bits) {
  // ~50k-face Luma Genie meshes: at 10 bits most stay manifold and must round-trip.
  int ok = 0;
  for (const char* name : {"luma_box.glb", "luma_bunny.glb", "luma_cat.glb", "luma_helmet.glb", "luma_humanoid.glb"})
    ok += check_round_trip(read_mesh(test::shared_dir() + "/meshes/" + name), 10, name);
  EXPECT_GE(ok, 4);
}

TEST(RoundTrip, GeneratedMeshesAt7And9Bits) {
  struct Case { const char* name; Mesh m; };
  std::vector<Case> cases = {
      {"grid 12x9", grid_mesh(12, 9)},
      {"sphere 10x16", uv_sphere(10, 16)},
      {"torus 24x12", torus(24, 12)},
      {"open strip 40", open_strip(40)},
  };
  Mesh many = uv_sphere(6, 8);
  for (int i = 1; i < 6; ++i) many = concat(many, i % 2 ? torus(12, 8) : grid_mesh(4, 3), 2.5 * i);
  cases.push_back({"many components", many});
  for (auto& c : cases)
    for (int bits : {7, 9}) EXPECT_TRUE(check_round_trip(c.m, bits, std::string(c.name) + " @" + std::to_string(bits)));
}

TEST(RoundTrip, EveryBitDepth) {
  // The torus's 128 vertices stay distinct on every grid from 5 bits up.
  for (int bits = 5; bits <= 10; ++bits)
    EXPECT_TRUE(check_round_trip(torus(16, 8), bits, "torus @" + std::to_string(bits))) << bits;
}

TEST(RoundTrip, SyntheticFamilies) {
  // Every procedural family (dataset synth) is promised tokenizable at 7 bits: the full round trip.
  for (SynthFamily f : synth_families())
    for (uint64_t seed = 0; seed < 5; ++seed)
      EXPECT_TRUE(check_round_trip(synth_mesh(f, seed), 7, synth_family_name(f) + " " + std::to_string(seed)));
}

TEST(RoundTrip, AssimpTestModels) {
  // Real meshes of many formats from Debian's assimp-testmodels; every tokenizable one
  // must round-trip. Unreadable or non-manifold ones are counted, not failed.
  const std::string root = "/usr/share/assimp/models";
  if (!std::filesystem::exists(root)) GTEST_SKIP() << "assimp-testmodels not installed";
  std::vector<std::string> files;
  for (auto& e : std::filesystem::recursive_directory_iterator(root)) {
    if (!e.is_regular_file() || e.file_size() > 300000) continue;
    std::string ext = e.path().extension().string();
    std::transform(ext.begin(), ext.end(), ext.begin(), ::tolower);
    if (ext == ".obj" || ext == ".ply" || ext == ".off" || ext == ".stl" || ext == ".3ds" || ext == ".glb")
      files.push_back(e.path().string());
  }
  std::sort(files.begin(), files.end());
  int tested = 0, skipped = 0;
  for (const auto& f : files) {
    try {
      Mesh m = read_mesh(f);
      if (m.F.size() > 20000) continue;
      if (check_round_trip(m, 7, f)) ++tested; else ++skipped;
    } catch (const Error&) {
      ++skipped;
    }
  }
  std::printf("assimp-testmodels: %d round-tripped, %d not tokenizable or unreadable\n", tested, skipped);
  EXPECT_GE(tested, 20);
}

}  // namespace
