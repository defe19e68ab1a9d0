#pragma once
// One dataset sample in binary: the cleaned quantized mesh (the tokenizer's input) and the
// same mesh at 16-bit precision (for training-time re-augmentation). Records are stored in
// shard files "shard-NNNNN.tmds" = "TMDS" u32 version u32 count, then records; the manifest
// gives each record's shard, offset, length and CRC-32.
// Record: "TMDR" | u32 payload length | payload | u32 CRC-32 of the payload.
// Payload: u8 bits | u32 nv | u32 nf | u16 V[nv][3] | idx F[nf][3] |
//          u32 nv16 | u32 nf16 | u16 V16[nv16][3] | idx F16[nf16][3]
// where idx is u16 when the vertex count is <= 65535, else u32.
// Why 16-bit rather than floats: the normalized mesh lives on [-0.5, 0.5]; 16 bits give a
// step of 1.5e-5 (500 times finer than the 7-bit grid, 60 times finer than 10-bit) at 6
// bytes per vertex, and welding at 16 bits removes the exact duplicates that UV seams leave.
#include <cstdint>
#include <string>
#include <string_view>

#include "treemesh/mesh/mesh.hpp"

namespace treemesh {

inline constexpr uint32_t kShardVersion = 1;
inline constexpr int kFineBits = 16;

struct SampleMeshes {
  QuantMesh quant;  // cleaned and sorted at the dataset's bits (quantize_and_clean)
  QuantMesh fine;   // bits = 16: normalized mesh, welded, degenerate faces dropped
};

// [O(V + F)]
std::string encode_sample_record(const SampleMeshes& s);
// Checks magic, length, CRC and every index. Throws Error "WHERE: ..." [O(V + F)]
SampleMeshes decode_sample_record(std::string_view bytes, const std::string& where);
uint32_t crc32_of(std::string_view bytes);

std::string shard_header(uint32_t count);
// Checks a shard's header; returns the record count. Throws Error.
uint32_t check_shard_header(std::string_view bytes, const std::string& where);

// The 16-bit normalized mesh of a float mesh that is already normalized. [O(V log V + F)]
QuantMesh fine_mesh(const Mesh& normalized);

// Float mesh of a 16-bit (or any-bit) quantized mesh on [-0.5, 0.5]. [O(V + F)]
Mesh fine_to_float(const QuantMesh& fine);

}  // namespace treemesh
