// The checks read_mesh makes before assimp reads a file (src/mesh/formats/scene_guard.hpp):
// each hostile file of the issue, re-created, gets a one-line Error naming the file and the
// problem, quickly and without a large allocation; real files still read.
#include <gtest/gtest.h>

#include <chrono>
#include <cstring>
#include <fstream>
#include <string>

#include "test_util.hpp"
#include "treemesh/error.hpp"
#include "treemesh/mesh/io.hpp"

namespace treemesh {
namespace {

void write_bytes(const std::string& path, const std::string& bytes) {
  std::ofstream(path, std::ios::binary) << bytes;
}

std::string u32(uint32_t v) { return std::string(reinterpret_cast<const char*>(&v), 4); }
std::string f32(float v) { return std::string(reinterpret_cast<const char*>(&v), 4); }

// A glTF document with one triangle (inline base64 buffer) and the given nodes and roots.
std::string gltf(const std::string& nodes, const std::string& roots) {
  // 9 floats: (0,0,0) (1,0,0) (0,1,0), base64
  const std::string b64 = "AAAAAAAAAAAAAAAAAACAPwAAAAAAAAAAAAAAAAAAgD8AAAAA";
  return R"({"asset":{"version":"2.0"},"scene":0,"scenes":[{"nodes":)" + roots + R"(}],"nodes":)" + nodes +
         R"(,"meshes":[{"primitives":[{"attributes":{"POSITION":0}}]}],"accessors":[{"bufferView":0,"componentType":5126,"count":3,"type":"VEC3","min":[0,0,0],"max":[1,1,0]}],"bufferViews":[{"buffer":0,"byteLength":36}],"buffers":[{"byteLength":36,"uri":"data:application/octet-stream;base64,)" +
         b64 + R"("}]})";
}

// read_mesh(path) fails, fast, with a message containing `what` and the path.
void expect_refused(const std::string& path, const std::string& what) {
  const auto t0 = std::chrono::steady_clock::now();
  try {
    read_mesh(path);
    ADD_FAILURE() << path << " was read";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find(what), std::string::npos) << e.what();
    EXPECT_EQ(std::string(e.what()).rfind(path, 0), 0u) << e.what();
    EXPECT_EQ(std::string(e.what()).find('\n'), std::string::npos) << e.what();
  }
  EXPECT_LT(std::chrono::steady_clock::now() - t0, std::chrono::seconds(5)) << path;
}

TEST(SceneGuard, GltfNodeChainsSharedNodesAndLyingAccessors) {
  const std::string dir = test::temp_dir();
  // A small tree reads: two roots, one child each, the triangle instanced under both.
  write_bytes(dir + "/ok.gltf", gltf(R"([{"children":[1]},{"mesh":0},{"children":[3]},{"mesh":0,"translation":[5,0,0]}])", "[0,2]"));
  EXPECT_EQ(read_mesh(dir + "/ok.gltf").F.size(), 2u);
  for (int n : {20000, 200000}) {
    std::string nodes = "[";
    for (int i = 0; i + 1 < n; ++i) nodes += R"({"children":[)" + std::to_string(i + 1) + "]},";
    nodes += R"({"mesh":0}])";
    write_bytes(dir + "/chain.gltf", gltf(nodes, "[0]"));
    expect_refused(dir + "/chain.gltf", "deeper than 256 levels");
  }
  // 30 levels, each node's two children the same node: 2^30 instances of one mesh.
  std::string dag = "[";
  for (int i = 0; i < 30; ++i) dag += R"({"children":[)" + std::to_string(i + 1) + "," + std::to_string(i + 1) + "]},";
  dag += R"({"mesh":0}])";
  write_bytes(dir + "/dag.gltf", gltf(dag, "[0]"));
  expect_refused(dir + "/dag.gltf", "has two parents");
  write_bytes(dir + "/cycle.gltf", gltf(R"([{"children":[1]},{"children":[0],"mesh":0}])", "[0]"));
  expect_refused(dir + "/cycle.gltf", "is also a child of node 1");
  std::string lying = gltf(R"([{"mesh":0}])", "[0]");
  lying.replace(lying.find(R"("count":3)"), 9, R"("count":1000000000)");
  write_bytes(dir + "/count.gltf", lying);
  expect_refused(dir + "/count.gltf", "accessor 0 claims 1000000000 elements");
  std::string deep = std::string(100000, '[') + std::string(100000, ']');
  write_bytes(dir + "/deep.gltf", deep);
  expect_refused(dir + "/deep.gltf", "nested deeper than");
}

TEST(SceneGuard, GlbChunkLengthsMustFitTheFile) {
  const std::string dir = test::temp_dir();
  // The buffer is the BIN chunk (no uri).
  std::string json = gltf(R"([{"mesh":0}])", "[0]");
  json.erase(json.find(R"(,"uri")"), json.find("\"}]}") + 1 - json.find(R"(,"uri")"));
  json.resize((json.size() + 3) / 4 * 4, ' ');
  std::string bin;
  for (float v : {0.f, 0.f, 0.f, 1.f, 0.f, 0.f, 0.f, 1.f, 0.f}) bin += f32(v);
  const std::string bin_chunk = u32(36) + u32(0x004E4942) + bin;
  auto glb = [&](uint32_t total, uint32_t json_len) {
    return u32(0x46546C67) + u32(2) + u32(total) + u32(json_len) + u32(0x4E4F534A) + json;
  };
  write_bytes(dir + "/ok.glb", glb(uint32_t(20 + json.size() + bin_chunk.size()), uint32_t(json.size())) + bin_chunk);
  EXPECT_EQ(read_mesh(dir + "/ok.glb").F.size(), 1u);
  write_bytes(dir + "/lie.glb", glb(uint32_t(20 + json.size()), 0xFFFFFF00u));
  expect_refused(dir + "/lie.glb", "JSON chunk of 4294967040 bytes");
  write_bytes(dir + "/total.glb", glb(0x7FFFFFFFu, uint32_t(json.size())));
  expect_refused(dir + "/total.glb", "header says 2147483647 bytes");
  write_bytes(dir + "/bin.glb", glb(uint32_t(20 + json.size() + 8), uint32_t(json.size())) + u32(0xFFFFFFF0u) + u32(0x004E4942));
  expect_refused(dir + "/bin.glb", "claims 4294967280 bytes");
}

TEST(SceneGuard, PlyHeadersAndListCounts) {
  const std::string dir = test::temp_dir();
  write_bytes(dir + "/noend.ply", "ply\nformat ascii 1.0\ncomment x\n");  // the issue's 31 bytes: hung
  expect_refused(dir + "/noend.ply", "no end_header");
  const std::string head = "ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
                           "property float z\nelement face 1\nproperty list uchar uint vertex_indices\nend_header\n";
  std::string verts;
  for (float v : {0.f, 0.f, 0.f, 1.f, 0.f, 0.f, 0.f, 1.f, 0.f}) verts += f32(v);
  const std::string tri = u32(0) + u32(1) + u32(2);
  write_bytes(dir + "/ok.ply", head + verts + '\x03' + tri);
  EXPECT_EQ(read_mesh(dir + "/ok.ply").F.size(), 1u);
  std::string bomb = head;
  bomb.replace(bomb.find("list uchar uint"), 15, "list uint uint");
  write_bytes(dir + "/bomb.ply", bomb + verts + u32(0xFFFFFFFFu) + tri);  // the issue's 2^32 - 1: bad_alloc
  expect_refused(dir + "/bomb.ply", "list of 4294967295 values");
  std::string many = head;
  many.replace(many.find("element face 1"), 14, "element face 4294967295");
  write_bytes(dir + "/many.ply", many + verts + '\x03' + tri);
  expect_refused(dir + "/many.ply", "declares 4294967295 face elements");
  write_bytes(dir + "/cut.ply", head + verts.substr(0, 20));
  expect_refused(dir + "/cut.ply", "need 36 bytes");
  write_bytes(dir + "/ascii.ply", "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
                                  "property float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n"
                                  "0 0 0\n1 0 0\n0 1 0\n4000000000 0 1 2\n");
  expect_refused(dir + "/ascii.ply", "list of 4000000000 values");
}

TEST(SceneGuard, ColladaNestingAndOffCounts) {
  const std::string dir = test::temp_dir();
  std::string body;
  for (int i = 0; i < 100000; ++i) body += "<node>";
  for (int i = 0; i < 100000; ++i) body += "</node>";
  write_bytes(dir + "/nested.dae",
              R"(<?xml version="1.0"?><COLLADA xmlns="http://www.collada.org/2005/11/COLLADASchema" version="1.4.1">)"
              "<library_visual_scenes><visual_scene id=\"s\">" + body +
                  "</visual_scene></library_visual_scenes><scene><instance_visual_scene url=\"#s\"/></scene></COLLADA>");
  expect_refused(dir + "/nested.dae", "nested deeper than 256 levels");
  write_bytes(dir + "/big.off", "OFF\n# comment\n100000000 1 0\n0 0 0\n");
  expect_refused(dir + "/big.off", "declares 100000000 vertices");
  // A real Collada file of assimp's test models still reads.
  const std::string duck = "/usr/share/assimp/models/Collada/duck.dae";
  if (std::ifstream(duck).good()) { EXPECT_GT(read_mesh(duck).F.size(), 1000u); }
}

}  // namespace
}  // namespace treemesh
