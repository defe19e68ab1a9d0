// SuperTuxKart SPM reader and writer. Layout (little endian), as the game's loader reads it:
//   "SP" | u8 (version << 3) | kind (0 space-partitioned, 1 skinned, 2 static) |
//   u8 flags (1 normals, 2 vertex colours, 4 tangents) | f32 bbox[6] |
//   u16 materials, each: u8 n + texture name 1, u8 n + texture name 2 |
//   u16 sections, each: u16 buffers, each: u32 vertices (<= 65535), u32 indices,
//   u16 material; per vertex: f32 position[3], u32 packed normal (flag), colour (flag:
//   u8 marker, 3 more bytes unless it is 128), if the material has texture 1: 2 x f16 uv,
//   + 2 x f16 uv2 if it has texture 2, + u32 tangent (flag); skinned: i16 joints[4] +
//   f16 weights[4]; then indices, u8 when vertices <= 255 else u16.
//   Skinned files continue with armature data, which is not needed for the bind pose.
// Axes: Irrlicht's left-handed Y up. Z-up right-handed is (x, z, y) with the corner order
// reversed (the stored normals of supertuxkart-data 1.4 agree with that in 99.8% of files).
#include "treemesh/util/bytes.hpp"
#include "treemesh/util/byte_reader.hpp"
#include "treemesh/mesh/formats/game_formats.hpp"

namespace treemesh {
namespace {
constexpr uint8_t kSpmVersion = 1;
struct SpmMaterial {
  bool texture1 = false, texture2 = false;
};
}  // namespace

// [O(size)]
Mesh parse_spm(std::string_view bytes, const std::string& where) {
  ByteReader r(bytes, where);
  if (r.bytes(2, "file header") != "SP") r.error("not an SPM file (magic is not \"SP\")");
  const uint8_t kind_byte = r.u8("file header");
  const int version = kind_byte >> 3;
  const int kind = kind_byte & 0x07;
  if (version != kSpmVersion) fail("{} offset 2: SPM version {} is not supported (only 1)", where, version);
  if (kind == 0) fail("{} offset 2: space-partitioned SPM is not supported", where);
  if (kind > 2) fail("{} offset 2: unknown SPM kind {}", where, kind);
  const bool skinned = kind == 1;
  const uint8_t flags = r.u8("file header");
  const bool has_normal = flags & 1, has_colour = flags & 2, has_tangent = flags & 4;
  r.skip(24, "bounding box");
  const uint16_t material_count = r.u16("material table");
  std::vector<SpmMaterial> materials(material_count);
  for (auto& m : materials) {
    uint8_t n = r.u8("material table");
    r.skip(n, "material table");
    m.texture1 = n > 0;
    n = r.u8("material table");
    r.skip(n, "material table");
    m.texture2 = n > 0;
  }
  Mesh out;
  const uint16_t sections = r.u16("section table");
  for (uint32_t s = 0; s < sections; ++s) {
    const uint16_t buffers = r.u16("section header");
    for (uint32_t b = 0; b < buffers; ++b) {
      const uint32_t vertices = r.u32("buffer header");
      const uint32_t indices = r.u32("buffer header");
      const uint16_t material = r.u16("buffer header");
      if (vertices > 65535) r.error("buffer {} has {} vertices (more than 65535)", b, vertices);
      if (material >= material_count)
        r.error("buffer {} uses material {} of {}", b, material, material_count);
      if (indices % 3 != 0) r.error("buffer {} index count {} is not a multiple of 3", b, indices);
      const SpmMaterial& mat = materials[material];
      size_t fixed = 12 + (has_normal ? 4 : 0) + (skinned ? 16 : 0);
      if (mat.texture1) fixed += 4 + (mat.texture2 ? 4 : 0) + (has_tangent ? 4 : 0);
      r.need_array(vertices, fixed + (has_colour ? 1 : 0), "vertex block");
      const size_t base = out.V.size();
      for (uint32_t v = 0; v < vertices; ++v) {
        float x = r.f32("vertex block"), y = r.f32("vertex block"), z = r.f32("vertex block");
        out.V.push_back({x, z, y});
        if (has_normal) r.skip(4, "vertex block");
        if (has_colour && r.u8("vertex block") != 128) r.skip(3, "vertex block");
        r.skip(fixed - 12 - (has_normal ? 4 : 0), "vertex block");
      }
      const int index_size = vertices > 255 ? 2 : 1;
      r.need_array(indices, index_size, "index block");
      for (uint32_t f = 0; f < indices / 3; ++f) {
        uint32_t c[3];
        for (auto& ci : c) {
          ci = index_size == 2 ? r.u16("index block") : r.u8("index block");
          if (ci >= vertices)
            fail("{} offset {}: buffer {} face {} uses vertex {} of {}", where,
                 r.offset() - index_size, b, f, ci, vertices);
        }
        out.F.push_back({int32_t(base + c[0]), int32_t(base + c[2]), int32_t(base + c[1])});
      }
    }
  }
  return out;
}

// Static SPM, no normals or textures, one buffer per 65535 vertices is not needed for the
// small fixtures: throws Error above 65535 vertices. [O(V + F)]
std::string write_spm(const Mesh& m) {
  if (m.V.size() > 65535) fail("write_spm: {} vertices (at most 65535)", m.V.size());
  std::string s = "SP";
  put<uint8_t>(s, (kSpmVersion << 3) | 2);
  put<uint8_t>(s, 0);
  for (int i = 0; i < 6; ++i) put<float>(s, 0.0f);
  put<uint16_t>(s, 1);
  put<uint8_t>(s, 0);
  put<uint8_t>(s, 0);
  put<uint16_t>(s, 1);  // sections
  put<uint16_t>(s, 1);  // buffers
  put<uint32_t>(s, m.V.size());
  put<uint32_t>(s, m.F.size() * 3);
  put<uint16_t>(s, 0);
  for (auto& v : m.V) {
    put<float>(s, float(v[0]));
    put<float>(s, float(v[2]));
    put<float>(s, float(v[1]));
  }
  for (auto& f : m.F)
    for (int c : {0, 2, 1}) {
      if (m.V.size() > 255)
        put<uint16_t>(s, f[c]);
      else
        put<uint8_t>(s, f[c]);
    }
  return s;
}

}  // namespace treemesh
