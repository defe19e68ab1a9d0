// The software rasterizer draws the mesh inside its silhouette and nothing outside; the PNG
// it writes decodes (libpng) to the same pixels.
#include <gtest/gtest.h>

#include "eval_shapes.hpp"
#include "treemesh/error.hpp"
#include "treemesh/eval/render.hpp"
#include "treemesh/mesh/formats/format_table.hpp"
#include "treemesh/mesh/io.hpp"
#include "test_util.hpp"

using namespace treemesh;
using namespace treemesh::eval;
using namespace treemesh::eval::test;

namespace {
bool is_background(const Image& im, int x, int y) { return im.at(x, y) == kBackground; }
}  // namespace

TEST(EvalRender, SphereFillsItsDiskAndLeavesCornersEmpty) {
  Image im = render_mesh(icosphere(3), {.size = 128});
  ASSERT_EQ(im.width, 128);
  // The sphere projects to a centered disk of radius 0.45 * size (0.9 margin fit).
  EXPECT_FALSE(is_background(im, 64, 64));
  EXPECT_FALSE(is_background(im, 64 + 40, 64));
  EXPECT_TRUE(is_background(im, 2, 2));
  EXPECT_TRUE(is_background(im, 125, 125));
  int64_t inside = 0, covered = 0;
  for (int y = 0; y < 128; ++y)
    for (int x = 0; x < 128; ++x) {
      double r = std::hypot(x + 0.5 - 64, y + 0.5 - 64);
      if (r < 0.40 * 128) {
        ++inside;
        covered += !is_background(im, x, y);
      } else if (r > 0.47 * 128) {
        EXPECT_TRUE(is_background(im, x, y)) << x << "," << y;
      }
    }
  EXPECT_EQ(covered, inside);
}

TEST(EvalRender, BackFacesAreOrangeAndWireframeDarkens) {
  Image front = render_mesh(icosphere(2), {.size = 96, .wireframe = false});
  Image back = render_mesh(flipped(icosphere(2)), {.size = 96, .wireframe = false});
  auto c = front.at(48, 48), d = back.at(48, 48);
  EXPECT_GT(c[2], c[0]);  // blue-grey front
  EXPECT_GT(d[0], d[2]);  // orange back
  Image wire = render_mesh(icosphere(2), {.size = 96});
  int64_t darker = 0;
  for (size_t i = 0; i < wire.rgb.size(); ++i) darker += wire.rgb[i] + 30 < front.rgb[i];
  EXPECT_GT(darker, 100);
}

TEST(EvalRender, PngRoundTripsThroughLibpng) {
  Image im = render_mesh(box({0, 0, 0}, {1, 2, 3}), {.size = 64});
  std::string png = encode_png(im);
  EXPECT_EQ(png.substr(1, 3), "PNG");
  Image back = decode_png(png);
  EXPECT_EQ(back.width, 64);
  EXPECT_EQ(back.rgb, im.rgb);
  EXPECT_THROW(decode_png("not a png at all"), Error);
  EXPECT_THROW(decode_png(png.substr(0, png.size() / 2)), Error);
  EXPECT_THROW(render_mesh(icosphere(1), {.size = 4}), Error);
}

// `render --up y` shows a Y-up file upright: the same picture as the mesh turned Z up by hand
// and rendered as it is, and not the picture of the file taken as Z up.
TEST(EvalRender, CliUpAxisTurnsYUpMeshesUpright) {
  const std::string dir = treemesh::test::temp_dir(), cli = treemesh::test::cli();
  Mesh m = read_mesh(treemesh::test::fixtures_dir() + "/../../examples/objaverse_nut.obj");
  write_mesh(m, dir + "/y_up.obj");
  turn_z_up(m, UpAxis::Y);
  write_mesh(m, dir + "/z_up.obj");
  std::string out;
  ASSERT_EQ(treemesh::test::run(cli + " render " + dir + "/y_up.obj -o " + dir + "/a.png --size 96 --up y", &out), 0)
      << out;
  ASSERT_EQ(treemesh::test::run(cli + " render " + dir + "/z_up.obj -o " + dir + "/b.png --size 96", &out), 0) << out;
  ASSERT_EQ(treemesh::test::run(cli + " render " + dir + "/y_up.obj -o " + dir + "/c.png --size 96", &out), 0) << out;
  EXPECT_EQ(read_file(dir + "/a.png"), read_file(dir + "/b.png"));
  EXPECT_NE(read_file(dir + "/a.png"), read_file(dir + "/c.png"));
  EXPECT_EQ(treemesh::test::run(cli + " render " + dir + "/y_up.obj -o " + dir + "/d.png --up x 2>&1", &out), 2) << out;
}
