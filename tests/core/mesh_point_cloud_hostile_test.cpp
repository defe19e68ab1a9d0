// Every point-cloud reader (.xyz, .pts, ascii and binary PLY, .npy float32 / float64, ascii
// and binary .pcd) on hostile versions of a real cloud (500 points sampled on
// examples/objaverse_nut.obj): cut at each 1/64 of the file, a byte flipped at each 1/64,
// header counts of 0, 1 and 2^63, and .npy headers numpy writes for Fortran order, big
// endian and object arrays. Each ends in sane points (finite, no more than the file holds)
// or one treemesh::Error line naming the file; a std::bad_alloc or length_error (a claimed
// count allocated) fails the test, and parsing goes through ExactBytes so that ASan sees any
// over-read (scripts/test-sanitize.sh).
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <functional>

#include "exact_bytes.hpp"
#include "test_util.hpp"
#include "treemesh/error.hpp"
#include "treemesh/mesh/formats/format_table.hpp"
#include "treemesh/mesh/formats/point_cloud.hpp"
#include "treemesh/mesh/io.hpp"
#include "treemesh/mesh/sampling.hpp"
#include "treemesh/util/bytes.hpp"

using namespace treemesh;

namespace {

constexpr int kPoints = 500;

std::vector<Point3f> real_cloud() {
  const Mesh m = read_mesh(test::fixtures_dir() + "/../../examples/objaverse_nut.obj");
  std::vector<Point3f> out;
  for (const Vec3& p : sample_surface_points(m, kPoints, 7)) out.push_back({float(p[0]), float(p[1]), float(p[2])});
  return out;
}

std::string num(float v) {
  char b[32];
  std::snprintf(b, sizeof b, "%.9g", double(v));
  return b;
}

std::string xyz_lines(const std::vector<Point3f>& P) {
  std::string s;
  for (const auto& p : P) s += num(p[0]) + " " + num(p[1]) + " " + num(p[2]) + "\n";
  return s;
}

std::string ply(const std::vector<Point3f>& P, bool binary, const std::string& count) {
  std::string s = std::string("ply\nformat ") + (binary ? "binary_little_endian" : "ascii") +
                  " 1.0\ncomment sampled on objaverse_nut.obj\nelement vertex " + count +
                  "\nproperty float x\nproperty float y\nproperty float z\nproperty uchar k\nend_header\n";
  for (const auto& p : P) {
    if (binary) {
      for (float c : p) put<float>(s, c);
      put<uint8_t>(s, 7);
    } else {
      s += num(p[0]) + " " + num(p[1]) + " " + num(p[2]) + " 7\n";
    }
  }
  return s;
}

// A .npy file as numpy.save writes it: header dict padded to 64 bytes, then the data.
std::string npy(const std::vector<Point3f>& P, const std::string& descr, const std::string& fortran,
                const std::string& rows) {
  std::string header = "{'descr': '" + descr + "', 'fortran_order': " + fortran + ", 'shape': (" + rows + ", 3), }";
  while ((10 + header.size() + 1) % 64 != 0) header += ' ';
  header += '\n';
  std::string s = "\x93NUMPY";
  s += char(1), s += char(0);
  put<uint16_t>(s, uint16_t(header.size()));
  s += header;
  for (const auto& p : P)
    for (float c : p) descr == "<f8" ? put<double>(s, double(c)) : put<float>(s, c);
  return s;
}

std::string pcd(const std::vector<Point3f>& P, bool binary, const std::string& count) {
  std::string s = "# .PCD v0.7\nVERSION 0.7\nFIELDS x y z intensity\nSIZE 4 4 4 4\nTYPE F F F F\nCOUNT 1 1 1 1\n"
                  "WIDTH " + count + "\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS " + count + "\nDATA " +
                  (binary ? "binary" : "ascii") + "\n";
  for (const auto& p : P) {
    if (binary) {
      for (float c : p) put<float>(s, c);
      put<float>(s, 1.f);
    } else {
      s += num(p[0]) + " " + num(p[1]) + " " + num(p[2]) + " 1\n";
    }
  }
  return s;
}

struct Case {
  std::string name;  // the file name: its extension picks the reader
  std::function<std::string(const std::string& count)> bytes;  // the file, its header count as given
};

std::vector<Case> cases(const std::vector<Point3f>& P) {
  return {
      {"cloud.xyz", [P](const std::string&) { return "# x y z\n" + xyz_lines(P); }},
      {"cloud.pts", [P](const std::string& c) { return c + "\n" + xyz_lines(P); }},
      {"ascii.ply", [P](const std::string& c) { return ply(P, false, c); }},
      {"binary.ply", [P](const std::string& c) { return ply(P, true, c); }},
      {"f4.npy", [P](const std::string& c) { return npy(P, "<f4", "False", c); }},
      {"f8.npy", [P](const std::string& c) { return npy(P, "<f8", "False", c); }},
      {"ascii.pcd", [P](const std::string& c) { return pcd(P, false, c); }},
      {"binary.pcd", [P](const std::string& c) { return pcd(P, true, c); }},
  };
}

// Parses `bytes` as `name`'s format. Returns "" and checks the points for sanity, or the
// error's message, which must be one line naming the file. Anything but treemesh::Error
// escapes and fails the test. [O(bytes)]
std::string outcome(const std::string& name, std::string_view bytes, size_t max_points) {
  const MeshFormat* f = format_of(name);
  EXPECT_TRUE(f && f->read_points) << name;
  if (!f || !f->read_points) return "no reader";
  const test::ExactBytes exact(bytes);
  try {
    const std::vector<Point3f> pts = f->read_points(exact.view(), name);
    EXPECT_LE(pts.size(), max_points) << name;
    for (size_t i = 0; i < pts.size(); ++i) {
      if (!(std::isfinite(pts[i][0]) && std::isfinite(pts[i][1]) && std::isfinite(pts[i][2]))) {
        ADD_FAILURE() << name << ": point " << i << " is not finite";
        break;
      }
    }
    return "";
  } catch (const Error& e) {
    const std::string m = e.what();
    EXPECT_EQ(m.rfind(name + ": ", 0), 0u) << m;
    EXPECT_EQ(m.find('\n'), std::string::npos) << m;
    return m.empty() ? "empty message" : m;
  }
}

}  // namespace

// The untouched files read back the 500 points exactly; each cut at k/64 of the file and each
// byte flipped at k/64 ends in sane points or one line.
TEST(PointCloudHostile, CutsAndFlippedBytesOfEveryReader) {
  const std::vector<Point3f> P = real_cloud();
  ASSERT_EQ(P.size(), size_t(kPoints));
  for (const Case& c : cases(P)) {
    const std::string full = c.bytes(std::to_string(P.size()));
    const MeshFormat* f = format_of(c.name);
    ASSERT_TRUE(f && f->read_points) << c.name;
    const std::vector<Point3f> back = f->read_points(full, c.name);
    ASSERT_EQ(back.size(), P.size()) << c.name;
    EXPECT_EQ(back.front(), P.front()) << c.name;
    EXPECT_EQ(back.back(), P.back()) << c.name;
    int errors = 0;
    for (size_t k = 0; k < 64; ++k) {
      const size_t at = full.size() * k / 64;
      errors += !outcome(c.name, std::string_view(full).substr(0, at), P.size()).empty();
      for (unsigned char x : {0xFFu, 0x01u, 0x80u}) {
        std::string flipped = full;
        flipped[at] = char(static_cast<unsigned char>(flipped[at]) ^ x);
        outcome(c.name, flipped, P.size());
      }
    }
    // a cut inside the data of a format that states its count is always refused
    if (c.name != "cloud.xyz" && c.name != "ascii.pcd") {
      EXPECT_GE(errors, 60) << c.name;
    }
  }
}

// Header counts of 0, 1, 2^63 (and 2^64 - 1, -1): 0 and 1 read that many points or say the
// count is wrong; the huge ones are refused before anything of their size is allocated.
TEST(PointCloudHostile, HeaderCountsZeroOneAndTwoToThe63) {
  const std::vector<Point3f> P = real_cloud();
  for (const Case& c : cases(P)) {
    if (c.name == "cloud.xyz") continue;  // states no count
    for (const char* count : {"0", "1", "9223372036854775808", "9223372036854775807", "18446744073709551615", "-1"}) {
      const std::string m = outcome(c.name, c.bytes(count), P.size());
      const bool small = std::string(count) == "0" || std::string(count) == "1";
      if (!small) {
        EXPECT_NE(m, "") << c.name << " count " << count;
      }
      // binary files hold their points at fixed places: a smaller count reads a prefix
      if (small && (c.name == "binary.ply" || c.name == "binary.pcd")) {
        EXPECT_EQ(m, "") << c.name << " count " << count;
      }
    }
  }
}

// .npy headers of arrays treemesh does not read: each one line saying why. Fortran order
// (np.asfortranarray), big endian ('>f4', '>f8'), object arrays ('|O'), and a Fortran
// header of 0 rows.
TEST(PointCloudHostile, NpyFortranBigEndianAndObjectArrays) {
  const std::vector<Point3f> P = real_cloud();
  const std::string n = std::to_string(P.size());
  struct Bad {
    std::string bytes, says;
  };
  const std::vector<Bad> bad = {
      {npy(P, "<f4", "True", n), "Fortran order is not supported"},
      {npy(P, ">f4", "False", n), "npy dtype >f4 is not supported"},
      {npy(P, ">f8", "False", n), "npy dtype >f8 is not supported"},
      {npy(P, "|O", "False", n), "npy dtype |O is not supported"},
      {npy({}, "<f4", "True", "0"), "Fortran order is not supported"},
  };
  for (const Bad& b : bad) {
    const std::string m = outcome("bad.npy", b.bytes, P.size());
    EXPECT_NE(m.find(b.says), std::string::npos) << m;
  }
}

// Values the text readers parse as doubles but that are no float32 (1e39) were stored as
// inf before; and a .pcd header whose COUNTs claim 200 x 2^20 values per point for a few
// hundred bytes of data was allocated (1.6 GB) before it was found short.
TEST(PointCloudHostile, HugeValuesAndColumnCountsAreRefused) {
  EXPECT_NE(outcome("big.xyz", "0 0 0\n1 1e39 2\n", 2).find("big.xyz: line 2: not finite"), std::string::npos);
  EXPECT_NE(outcome("big.pts", "1\n-1e39 0 0\n", 1).find("line 1: not finite"), std::string::npos);
  const std::string ply = "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\n"
                          "property float z\nend_header\n0 1e39 0\n";
  EXPECT_NE(outcome("big.ply", ply, 1).find("vertex 0 is not finite"), std::string::npos);
  std::string fields = "FIELDS x y z", size = "SIZE 4 4 4", type = "TYPE F F F", count = "COUNT 1 1 1";
  for (int i = 0; i < 200; ++i) fields += " f" + std::to_string(i), size += " 4", type += " F", count += " 1048576";
  const std::string wide =
      fields + "\n" + size + "\n" + type + "\n" + count + "\nPOINTS 2\nDATA ascii\n1 2 3 4 5 6\n7 8 9 10 11 12\n";
  EXPECT_NE(outcome("wide.pcd", wide, 2).find("values per point"), std::string::npos);
  // COUNT past int (atoi's overflow was undefined): the field is refused
  const std::string huge_count = "FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 99999999999999\nPOINTS 1\nDATA ascii\n1 2 3\n";
  EXPECT_NE(outcome("count.pcd", huge_count, 1).find("bad SIZE"), std::string::npos);
}
