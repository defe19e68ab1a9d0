// Sample records and shard headers (see shard_format.hpp).
#include "treemesh/util/bytes.hpp"
#include "treemesh/data/shard_format.hpp"

#include <zlib.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <map>

#include "treemesh/util/byte_reader.hpp"
#include "treemesh/error.hpp"
#include "treemesh/mesh/quantize.hpp"

namespace treemesh {
namespace {
void put_mesh(std::string& s, const QuantMesh& m) {
  put<uint32_t>(s, m.V.size());
  put<uint32_t>(s, m.F.size());
  for (auto& v : m.V)
    for (int32_t c : v) put<uint16_t>(s, uint16_t(c));
  const bool small = m.V.size() <= 65535;
  for (auto& f : m.F)
    for (int32_t c : f) small ? put<uint16_t>(s, uint16_t(c)) : put<uint32_t>(s, uint32_t(c));
}
QuantMesh get_mesh(ByteReader& r, int bits, const char* what) {
  QuantMesh m;
  m.bits = bits;
  const uint32_t nv = r.u32(what), nf = r.u32(what);
  r.need_array(nv, 6, what);
  m.V.resize(nv);
  const int32_t top = bits >= 16 ? 65535 : (1 << bits) - 1;
  for (auto& v : m.V)
    for (auto& c : v) {
      c = r.u16(what);
      if (c > top) r.error("{}: coordinate {} outside the {}-bit grid", what, c, bits);
    }
  const bool small = nv <= 65535;
  r.need_array(nf, small ? 6 : 12, what);
  m.F.resize(nf);
  for (auto& f : m.F)
    for (auto& c : f) {
      c = small ? int32_t(r.u16(what)) : int32_t(r.u32(what));
      if (c < 0 || uint32_t(c) >= nv) r.error("{}: face corner {} of {} vertices", what, c, nv);
    }
  return m;
}
}  // namespace

uint32_t crc32_of(std::string_view b) {
  uLong c = crc32(0L, Z_NULL, 0);
  // zlib takes uInt lengths: feed in 1 GiB pieces
  for (size_t off = 0; off < b.size(); off += (1u << 30)) {
    size_t n = std::min<size_t>(b.size() - off, 1u << 30);
    c = crc32(c, reinterpret_cast<const Bytef*>(b.data() + off), uInt(n));
  }
  return uint32_t(c);
}

std::string encode_sample_record(const SampleMeshes& s) {
  std::string payload;
  put<uint8_t>(payload, uint8_t(s.quant.bits));
  put_mesh(payload, s.quant);
  put_mesh(payload, s.fine);
  std::string out = "TMDR";
  put<uint32_t>(out, payload.size());
  out += payload;
  put<uint32_t>(out, crc32_of(payload));
  return out;
}

SampleMeshes decode_sample_record(std::string_view bytes, const std::string& where) {
  ByteReader r(bytes, where);
  if (r.bytes(4, "record header") != "TMDR") r.error("not a sample record (bad magic)");
  const uint32_t len = r.u32("record header");
  std::string_view payload = r.bytes(len, "record payload");
  const uint32_t crc = r.u32("record checksum");
  if (crc != crc32_of(payload)) fail("{}: record checksum mismatch (corrupt shard)", where);
  ByteReader p(payload, where);
  SampleMeshes s;
  const int bits = p.u8("record payload");
  if (bits < 5 || bits > 10) p.error("quantization bits {} outside 5..10", bits);
  s.quant = get_mesh(p, bits, "quantized mesh");
  s.fine = get_mesh(p, kFineBits, "16-bit mesh");
  if (p.remaining() != 0) p.error("{} trailing bytes in record", p.remaining());
  return s;
}

std::string shard_header(uint32_t count) {
  std::string s = "TMDS";
  put<uint32_t>(s, kShardVersion);
  put<uint32_t>(s, count);
  return s;
}

uint32_t check_shard_header(std::string_view bytes, const std::string& where) {
  ByteReader r(bytes, where);
  if (r.bytes(4, "shard header") != "TMDS") r.error("not a treemesh dataset shard (bad magic)");
  const uint32_t version = r.u32("shard header");
  if (version != kShardVersion) fail("{}: shard version {} (this build reads {})", where, version, kShardVersion);
  return r.u32("shard header");
}

QuantMesh fine_mesh(const Mesh& m, const QuantMesh& q) {
  std::map<IVec3, int32_t> cell_of;  // grid cell -> vertex of q
  for (size_t i = 0; i < q.V.size(); ++i) cell_of.emplace(q.V[i], int32_t(i));
  std::vector<std::array<double, 3>> sum(q.V.size(), {0, 0, 0});
  std::vector<int64_t> count(q.V.size(), 0);
  for (const Vec3& v : m.V) {
    IVec3 c;
    for (int k = 0; k < 3; ++k) c[k] = quantize_coord(v[k], q.bits);
    auto it = cell_of.find(c);
    if (it == cell_of.end()) continue;  // a vertex whose faces were all dropped
    for (int k = 0; k < 3; ++k) sum[it->second][k] += v[k];
    ++count[it->second];
  }
  QuantMesh fine;
  fine.bits = kFineBits;
  fine.F = q.F;
  fine.V.resize(q.V.size());
  for (size_t i = 0; i < q.V.size(); ++i)
    for (int k = 0; k < 3; ++k) {
      const double v = count[i] ? sum[i][k] / double(count[i]) : dequantize_coord(q.V[i][k], q.bits);
      int32_t f = int32_t(std::clamp(std::nearbyint((v + 0.5) * 65535.0), 0.0, 65535.0));
      // 16-bit rounding can cross a cell boundary: step toward the cell until it is inside,
      // so that re-quantizing the fine mesh gives q exactly
      const int32_t cell = q.V[i][k];
      for (int step = 0; step < 64 && quantize_coord(f / 65535.0 - 0.5, q.bits) != cell; ++step)
        f += quantize_coord(f / 65535.0 - 0.5, q.bits) < cell ? 1 : -1;
      fine.V[i][k] = std::clamp(f, 0, 65535);
    }
  return fine;
}

Mesh fine_to_float(const QuantMesh& q) {
  Mesh m;
  const double top = q.bits >= 16 ? 65535.0 : double((1 << q.bits) - 1);
  m.V.reserve(q.V.size());
  for (auto& v : q.V) m.V.push_back({v[0] / top - 0.5, v[1] / top - 0.5, v[2] / top - 0.5});
  m.F = q.F;
  return m;
}

}  // namespace treemesh
