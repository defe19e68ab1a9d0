// The PMD, SPM and G3D readers on real files from the Debian packages, on truncated copies
// of them, on random corruption (a fuzz loop), and in round trips through the writers.
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <random>
#include <sstream>

#include "exact_bytes.hpp"
#include "treemesh/error.hpp"
#include "treemesh/mesh/formats/format_table.hpp"
#include "treemesh/mesh/formats/game_formats.hpp"
#include "treemesh/mesh/io.hpp"

namespace treemesh {
namespace {

std::string fixture(const std::string& name) {
  return std::string(TREEMESH_TEST_DATA) + "/dataset/real/" + name;
}
std::string slurp(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream ss;
  ss << in.rdbuf();
  return ss.str();
}
using Parser = Mesh (*)(std::string_view, const std::string&);

struct RealFile {
  const char* name;
  Parser parse;
  size_t vertices, faces;
  Vec3 first_vertex_zup;  // the file's first position after the axis change
};
// Expected values from an independent Python parser (see fixtures/dataset/real/README.md).
const RealFile kReal[] = {
    {"0ad_kart_s_wall_s.pmd", parse_pmd, 119, 58, {-2.4750590, 0.6807489, 6.5998831}},
    {"megaglest_stone3.g3d", parse_g3d, 133, 150, {-0.2702210, 0.2061170, -0.6450711}},
    {"stk_tire.spm", parse_spm, 220, 316, {0.1163445, 0.3580726, 0.7200152}},
};

TEST(GameFormats, RealFilesParseWithExpectedCounts) {
  for (const auto& f : kReal) {
    SCOPED_TRACE(f.name);
    const MeshFormat* fmt = format_of(f.name);
    ASSERT_NE(fmt, nullptr);
    EXPECT_EQ(fmt->read_mesh, f.parse);  // the table sends the file to its reader
    Mesh m = read_mesh(fixture(f.name));
    EXPECT_EQ(m.V.size(), f.vertices);
    EXPECT_EQ(m.F.size(), f.faces);
    for (int k = 0; k < 3; ++k) EXPECT_NEAR(m.V[0][k], f.first_vertex_zup[k], 1e-6);
    for (auto& face : m.F)
      for (int c : face) ASSERT_TRUE(c >= 0 && c < int(m.V.size()));
  }
}

TEST(GameFormats, MissingFileIsAnError) {
  EXPECT_THROW(read_mesh("/nonexistent/x.pmd"), Error);
}

// Every strict prefix of a real file must give an Error naming the offset, never a crash;
// each prefix is its own exact-size allocation, so an over-read is caught under ASan.
TEST(GameFormats, EveryTruncatedCopyIsAnError) {
  for (const auto& f : kReal) {
    SCOPED_TRACE(f.name);
    const std::string bytes = slurp(fixture(f.name));
    ASSERT_GT(bytes.size(), 1000u);
    int truncated_messages = 0;
    for (size_t n = 0; n < bytes.size(); ++n) {
      try {
        const test::ExactBytes prefix(std::string_view(bytes).substr(0, n));
        f.parse(prefix.view(), "cut");
        ADD_FAILURE() << "prefix of " << n << " bytes parsed";
      } catch (const Error& e) {
        const std::string msg = e.what();
        EXPECT_EQ(msg.rfind("cut offset ", 0), 0u) << msg;
        truncated_messages += msg.find("truncated") != std::string::npos;
      }
    }
    EXPECT_GT(truncated_messages, int(bytes.size() * 9 / 10));
  }
}

TEST(GameFormats, TruncatedVertexBlockMessage) {
  const std::string bytes = slurp(fixture("0ad_kart_s_wall_s.pmd"));
  // Keep the header and data-size check happy: patch the data size to what is left.
  std::string cut = bytes.substr(0, 200);
  uint32_t ds = cut.size() - 12;
  std::memcpy(cut.data() + 8, &ds, 4);
  try {
    parse_pmd(cut, "wall.pmd");
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("wall.pmd offset 20: truncated vertex block"),
              std::string::npos)
        << e.what();
  }
}

// Random byte flips, splices and garbage: each input either parses into a mesh whose faces
// index its vertices, or throws treemesh::Error. 4,000 inputs per format, fixed seed.
TEST(GameFormats, FuzzLoopNeverCrashes) {
  std::mt19937 rng(12345);
  for (const auto& f : kReal) {
    SCOPED_TRACE(f.name);
    const std::string base = slurp(fixture(f.name));
    int parsed = 0, errors = 0;
    for (int it = 0; it < 4000; ++it) {
      std::string b = base;
      const int mode = it % 4;
      if (mode == 0) {  // flip a few bytes anywhere
        for (int k = 0; k < 1 + int(rng() % 4); ++k) b[rng() % b.size()] = char(rng());
      } else if (mode == 1) {  // corrupt the header region (counts, flags, sizes)
        b[rng() % std::min<size_t>(b.size(), 140)] = char(rng());
      } else if (mode == 2) {  // set a 32-bit field to a huge value
        size_t at = rng() % (b.size() - 4);
        uint32_t v = 0xFFFFFFF0u + rng() % 16;
        std::memcpy(b.data() + at, &v, 4);
      } else {  // garbage after a valid magic
        b.resize(rng() % 256 + 8);
        for (size_t k = 4; k < b.size(); ++k) b[k] = char(rng());
      }
      try {
        const test::ExactBytes exact(b);
        Mesh m = f.parse(exact.view(), "fuzz");
        for (auto& face : m.F)
          for (int c : face) ASSERT_TRUE(c >= 0 && c < int(m.V.size()));
        ++parsed;
      } catch (const Error&) {
        ++errors;
      }
    }
    EXPECT_GT(parsed, 0);
    EXPECT_GT(errors, 0);
  }
}

Mesh small_mesh() {
  Mesh m;
  m.V = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {0, 0, 1}};
  m.F = {{0, 2, 1}, {0, 1, 3}, {1, 2, 3}, {0, 3, 2}};
  return m;
}

TEST(GameFormats, WritersRoundTrip) {
  Mesh m = small_mesh();
  for (auto [name, s, parse] : {std::tuple{"pmd", write_pmd(m), Parser(parse_pmd)},
                                std::tuple{"spm", write_spm(m), Parser(parse_spm)},
                                std::tuple{"g3d", write_g3d(m, 3), Parser(parse_g3d)}}) {
    SCOPED_TRACE(name);
    Mesh r = parse(s, name);
    ASSERT_EQ(r.V.size(), m.V.size());
    ASSERT_EQ(r.F, m.F);
    for (size_t i = 0; i < m.V.size(); ++i)
      for (int k = 0; k < 3; ++k) EXPECT_FLOAT_EQ(r.V[i][k], m.V[i][k]);
  }
}

TEST(GameFormats, BadIndicesAndVersionsAreErrors) {
  Mesh m = small_mesh();
  m.F[2][1] = 7;  // the writers do not check; the readers must
  for (auto [s, parse] : {std::pair{write_pmd(m), Parser(parse_pmd)}, std::pair{write_spm(m), Parser(parse_spm)},
                          std::pair{write_g3d(m), Parser(parse_g3d)}}) {
    try {
      parse(s, "bad");
      ADD_FAILURE();
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find("uses vertex 7 of 4"), std::string::npos) << e.what();
    }
  }
  std::string g = write_g3d(small_mesh());
  g[3] = 3;
  EXPECT_THROW(parse_g3d(g, "v3"), Error);
  std::string p = write_pmd(small_mesh());
  p[4] = 9;
  EXPECT_THROW(parse_pmd(p, "v9"), Error);
}

}  // namespace
}  // namespace treemesh
