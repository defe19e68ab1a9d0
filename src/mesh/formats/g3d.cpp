// MegaGlest G3D version 4 reader and writer. Layout (little endian):
//   "G3D" u8 version(4) | u16 mesh count, u8 model type (0 = morph mesh)
//   per mesh: name[64], u32 frames, u32 vertices, u32 indices, f32 diffuse[3],
//     f32 specular[3], f32 specular power, f32 opacity, u32 properties, u32 texture mask,
//     name[64] per set bit of the mask, f32 positions[frames][vertices][3],
//     f32 normals[frames][vertices][3], f32 uv[vertices][2] if the mask is not 0,
//     u32 indices (triangle list).
// Axes are already Z up, right-handed, faces counter-clockwise (checked against the stored
// normals of megaglest-data 3.13: 90% of meshes agree, 0.8% disagree).
#include <bit>

#include "treemesh/util/bytes.hpp"
#include "treemesh/util/byte_reader.hpp"
#include "treemesh/mesh/formats/game_formats.hpp"

namespace treemesh {
namespace {
constexpr int kNameSize = 64;
constexpr int kMeshHeaderAfterName = 4 * 3 + 4 * 8 + 4 * 2;  // counts, colours, props, mask
}  // namespace

// [O(size)]
Mesh parse_g3d(std::string_view bytes, const std::string& where) {
  ByteReader r(bytes, where);
  std::string_view magic = r.bytes(3, "file header");
  if (magic != "G3D") r.error("not a G3D file (magic is not \"G3D\")");
  const uint8_t version = r.u8("file header");
  if (version != 4) fail("{} offset 3: G3D version {} is not supported (only 4)", where, version);
  const uint16_t mesh_count = r.u16("model header");
  const uint8_t type = r.u8("model header");
  if (type != 0) fail("{} offset 6: unknown G3D model type {}", where, type);
  Mesh out;
  for (uint32_t mi = 0; mi < mesh_count; ++mi) {
    r.need(kNameSize + kMeshHeaderAfterName, "mesh header");
    r.skip(kNameSize, "mesh header");
    const uint32_t frames = r.u32("mesh header");
    const uint32_t vertices = r.u32("mesh header");
    const uint32_t indices = r.u32("mesh header");
    r.skip(4 * 8, "mesh header");  // diffuse, specular, specular power, opacity
    r.u32("mesh header");          // properties (two-sided, custom colour)
    const uint32_t textures = r.u32("mesh header");
    if (frames == 0 && vertices != 0) r.error("mesh {} has {} vertices but 0 frames", mi, vertices);
    if (indices % 3 != 0) r.error("mesh {} index count {} is not a multiple of 3", mi, indices);
    r.need_array(std::popcount(textures), kNameSize, "texture names");
    r.skip(uint64_t(std::popcount(textures)) * kNameSize, "texture names");
    const uint64_t frame_values = uint64_t(frames) * vertices;  // < 2^64, no overflow
    r.need_array(frame_values, 12, "vertex block");
    const size_t base = out.V.size();
    out.V.reserve(base + vertices);
    for (uint32_t v = 0; v < vertices; ++v) {
      float x = r.f32("vertex block"), y = r.f32("vertex block"), z = r.f32("vertex block");
      out.V.push_back({x, y, z});
    }
    r.skip((frame_values - vertices) * 12, "vertex block");  // frames 1.. (animation poses)
    r.need_array(frame_values, 12, "normal block");
    r.skip(frame_values * 12, "normal block");
    if (textures != 0) {
      r.need_array(vertices, 8, "texture coordinate block");
      r.skip(uint64_t(vertices) * 8, "texture coordinate block");
    }
    r.need_array(indices, 4, "index block");
    out.F.reserve(out.F.size() + indices / 3);
    for (uint32_t f = 0; f < indices / 3; ++f) {
      Face face;
      for (int c = 0; c < 3; ++c) {
        const uint32_t i = r.u32("index block");
        if (i >= vertices)
          fail("{} offset {}: mesh {} face {} uses vertex {} of {}", where, r.offset() - 4, mi, f,
               i, vertices);
        face[c] = static_cast<int32_t>(base + i);
      }
      out.F.push_back(face);
    }
  }
  return out;
}

// One mesh, no textures; frames > 1 repeat the positions shifted along x. [O(frames V + F)]
std::string write_g3d(const Mesh& m, int frames) {
  std::string s = "G3D";
  put<uint8_t>(s, 4);
  put<uint16_t>(s, 1);
  put<uint8_t>(s, 0);
  std::string name(kNameSize, '\0');
  name.replace(0, 4, "mesh");
  s += name;
  put<uint32_t>(s, frames);
  put<uint32_t>(s, m.V.size());
  put<uint32_t>(s, m.F.size() * 3);
  for (int i = 0; i < 8; ++i) put<float>(s, i == 7 ? 1.0f : 0.5f);
  put<uint32_t>(s, 0);  // properties
  put<uint32_t>(s, 0);  // no textures
  for (int f = 0; f < frames; ++f)
    for (auto& v : m.V)
      for (int k = 0; k < 3; ++k) put<float>(s, float(v[k] + (k == 0 ? 0.1 * f : 0.0)));
  for (int f = 0; f < frames; ++f)
    for (size_t v = 0; v < m.V.size(); ++v)
      for (int k = 0; k < 3; ++k) put<float>(s, k == 2 ? 1.0f : 0.0f);
  for (auto& f : m.F)
    for (int c = 0; c < 3; ++c) put<uint32_t>(s, f[c]);
  return s;
}

}  // namespace treemesh
