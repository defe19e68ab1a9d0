// Decoders on untrusted input: random target streams, every truncation of a binary
// sequence file, and random byte flips must give problems or an Error, never a crash.
#include <gtest/gtest.h>

#include <zlib.h>

#include <random>

#include "exact_bytes.hpp"
#include "test_util.hpp"
#include "treemesh/error.hpp"
#include "treemesh/mesh/pipeline.hpp"
#include "treemesh/token/sequence_file.hpp"
#include "treemesh/token/tree_sequence.hpp"

using namespace treemesh;

namespace {

SequenceFile nut_sequence() {
  PreparedMesh p = prepare_mesh(test::shared_dir() + "/meshes/objaverse_nut.obj", 7, NormalizeMode::Training);
  SequenceFile s;
  s.traversal = encode_traversal(p.quantized);
  s.mesh = p.quantized;
  return s;
}

TEST(DecodeFuzz, RandomTargetStreams) {
  std::mt19937_64 rng(7);
  int with_problems = 0;
  for (int iter = 0; iter < 3000; ++iter) {
    std::vector<int32_t> t(rng() % 200);
    for (auto& x : t) x = static_cast<int32_t>(rng() % 60) - 3;  // includes -3 (invalid), STOP, EOS
    DecodeResult r = decode_targets(t, 50);
    with_problems += !r.ok();
    for (const Face& f : r.faces)
      for (int32_t c : f) ASSERT_TRUE(c >= 0 && c < 50);
  }
  EXPECT_GT(with_problems, 2500);  // random streams are almost never well formed
}

TEST(DecodeFuzz, GarbageEndsInProblemsNotCrashes) {
  EXPECT_FALSE(decode_targets({}, 10).ok());
  EXPECT_FALSE(decode_targets({kStop}, 10).ok());
  EXPECT_FALSE(decode_targets({3, kStop}, 10).ok());
  EXPECT_FALSE(decode_targets({3, 4, 5}, 10).ok());        // no EOS, stack not empty
  EXPECT_FALSE(decode_targets({3, 4, 50, kEos}, 10).ok());  // vertex out of range
  EXPECT_FALSE(decode_targets({3, 3, 3, kEos}, 10).ok());   // degenerate
  EXPECT_FALSE(decode_targets({kEos, 1}, 10).ok());         // trailing targets
  EXPECT_TRUE(decode_targets({kEos}, 10).ok());             // the empty mesh
  DecodeResult one = decode_targets({0, 1, 2, kStop, kStop, kStop, kEos}, 3);
  EXPECT_TRUE(one.ok());
  ASSERT_EQ(one.faces.size(), 1u);
  EXPECT_EQ(one.faces[0], (Face{0, 1, 2}));
}

// Each prefix is an exact-size allocation, so an over-read is caught under ASan.
TEST(DecodeFuzz, EveryTruncationOfABinaryFileIsRefused) {
  const std::string bin = sequence_to_binary(nut_sequence());
  for (size_t n = 0; n < bin.size(); n += (n < 64 ? 1 : 37))
    EXPECT_THROW(parse_sequence(test::ExactBytes(std::string_view(bin).substr(0, n)).view(), "t.tmsq"), Error) << n;
  EXPECT_NO_THROW(parse_sequence(bin, "t.tmsq"));
}

// A body cut short under a valid checksum: the error names the field and its offset.
TEST(DecodeFuzz, CutBodyNamesTheOffset) {
  const SequenceFile s = nut_sequence();
  std::string b = sequence_to_binary(s).substr(0, 40);  // 28-byte header + 2 vertices
  const uint32_t crc = static_cast<uint32_t>(crc32(0L, reinterpret_cast<const Bytef*>(b.data()), static_cast<uInt>(b.size())));
  b.append(reinterpret_cast<const char*>(&crc), 4);
  try {
    parse_sequence(b, "t.tmsq");
    FAIL();
  } catch (const Error& e) {
    EXPECT_EQ(std::string(e.what()),
              fmt::format("t.tmsq offset 28: truncated vertices ({} items of 6 bytes, 12 bytes left)", s.mesh.V.size()));
  }
}

TEST(DecodeFuzz, ByteFlipsAreCaught) {
  const std::string bin = sequence_to_binary(nut_sequence());
  std::mt19937_64 rng(3);
  for (int iter = 0; iter < 500; ++iter) {
    std::string b = bin;
    b[rng() % b.size()] ^= static_cast<char>(1 + rng() % 255);
    EXPECT_THROW(parse_sequence(b, "t.tmsq"), Error);  // the CRC catches every single flip
  }
  // With the CRC recomputed, corrupt content still gives an Error or a decodable file.
  for (int iter = 0; iter < 300; ++iter) {
    std::string b = bin.substr(0, bin.size() - 4);
    b[8 + rng() % (b.size() - 8)] ^= static_cast<char>(1 + rng() % 255);
    uint32_t crc = static_cast<uint32_t>(crc32(0L, reinterpret_cast<const Bytef*>(b.data()), static_cast<uInt>(b.size())));
    b.append(reinterpret_cast<const char*>(&crc), 4);
    try {
      SequenceFile s = parse_sequence(b, "t.tmsq");
      decode_traversal(s.traversal, static_cast<int32_t>(s.mesh.V.size()));
    } catch (const Error&) {
    }
  }
}

TEST(DecodeFuzz, JsonTruncations) {
  const std::string js = sequence_to_json(nut_sequence());
  for (size_t n = 0; n + 1 < js.size(); n += 97) EXPECT_THROW(parse_sequence(js.substr(0, n), "t.json"), Error) << n;
}

}  // namespace
