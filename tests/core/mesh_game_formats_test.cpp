// The PMD, SPM and G3D readers on real files from the Debian packages, on truncated copies
// of them, on random corruption (a fuzz loop), and in round trips through the writers.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <random>
#include <set>
#include <sstream>

#include "exact_bytes.hpp"
#include "test_util.hpp"
#include "treemesh/error.hpp"
#include "treemesh/mesh/formats/format_table.hpp"
#include "treemesh/mesh/formats/game_formats.hpp"
#include "treemesh/mesh/io.hpp"

namespace treemesh {
namespace {

std::string fixture(const std::string& name) {
  return treemesh::test::fixtures_dir() + "/dataset/real/" + name;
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
  const char* face_block;  // what the readers call the block of corner indices
};
// Expected values from an independent Python parser (see fixtures/dataset/real/README.md).
const RealFile kReal[] = {
    {"0ad_kart_s_wall_s.pmd", parse_pmd, 119, 58, {-2.4750590, 0.6807489, 6.5998831}, "face block"},
    {"megaglest_stone3.g3d", parse_g3d, 133, 150, {-0.2702210, 0.2061170, -0.6450711}, "index block"},
    {"stk_tire.spm", parse_spm, 220, 316, {0.1163445, 0.3580726, 0.7200152}, "index block"},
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

// Where a PMD file's face block ends, from its header (layout in pmd_format.cpp), without the
// reader under test. [O(1)]
size_t pmd_face_block_end(const std::string& b) {
  auto u32 = [&](size_t at) {
    uint32_t v;
    std::memcpy(&v, b.data() + at, 4);
    return v;
  };
  const uint32_t version = u32(4), vertices = u32(12), uv_sets = version >= 4 ? u32(16) : 1;
  const size_t faces_at = 16 + (version >= 4 ? 4 : 0) + size_t(vertices) * (24 + 8 * uv_sets + 4 + 16);
  return faces_at + 4 + 6 * size_t(u32(faces_at));
}

// Parses `bytes` (expected to be cut short) and checks the Error: "cut offset N: ..." with N
// inside the input. Returns the truncated block it names ("" for another error).
std::string truncation_error(Parser parse, std::string_view bytes) {
  // At the end of a readable page, so that a read past the end faults instead of reading on.
  test::GuardedBytes guarded(bytes);
  try {
    parse(guarded.view(), "cut");
  } catch (const Error& e) {
    const std::string msg = e.what();
    EXPECT_EQ(msg.rfind("cut offset ", 0), 0u) << msg;
    EXPECT_LE(std::strtoull(msg.c_str() + 11, nullptr, 10), bytes.size()) << msg;
    const size_t t = msg.find("truncated ");
    return t == std::string::npos ? "" : msg.substr(t + 10, msg.find(" (", t) - t - 10);
  }
  ADD_FAILURE() << "prefix of " << bytes.size() << " bytes parsed";
  return "";
}

// Every strict prefix of a real file must give an Error naming an offset inside it, never a
// crash or a read past its end. A PMD header states the data size, which alone catches every
// prefix; so PMD prefixes are also tried with that field set to what is left, which makes the
// vertex and face readers meet the cut.
TEST(GameFormats, EveryTruncatedCopyIsAnError) {
  for (const auto& f : kReal) {
    SCOPED_TRACE(f.name);
    const std::string bytes = slurp(fixture(f.name));
    ASSERT_GT(bytes.size(), 1000u);
    const bool pmd = f.parse == Parser(parse_pmd);
    const size_t face_end = pmd ? pmd_face_block_end(bytes) : 0;
    if (pmd) { ASSERT_LE(face_end, bytes.size()); }
    int truncated = 0, cuts = 0;
    std::set<std::string> blocks;
    for (size_t n = 0; n < bytes.size(); ++n) {
      std::vector<std::string> variants = {bytes.substr(0, n)};
      if (pmd && n >= 12 && n < face_end) {
        std::string patched = variants[0];
        const uint32_t left = uint32_t(n - 12);
        std::memcpy(patched.data() + 8, &left, 4);
        variants.push_back(patched);
      }
      for (const auto& v : variants) {
        const std::string block = truncation_error(f.parse, v);
        ++cuts;
        truncated += !block.empty();
        if (!block.empty()) blocks.insert(block);
      }
    }
    EXPECT_GT(truncated, cuts * 9 / 10);
    EXPECT_TRUE(blocks.count("vertex block")) << "no prefix ended in the vertex block";
    EXPECT_TRUE(blocks.count(f.face_block)) << "no prefix ended in the " << f.face_block;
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
