// Zip container parsing (APPNOTE 6.3: end of central directory, ZIP64 end record and
// locator, central directory headers with ZIP64 extra fields, local headers) and entry
// reads with pread / raw inflate. Nothing is trusted: every offset and size is checked
// against the file size before use, and deflate output is capped at the entry's size.
#include "treemesh/ckpt/zip_reader.hpp"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>
#include <zlib.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <unordered_set>

#include "treemesh/error.hpp"

namespace treemesh {
namespace {

constexpr uint32_t kEocdSig = 0x06054b50, kEocd64Sig = 0x06064b50, kLocatorSig = 0x07064b50;
constexpr uint32_t kCentralSig = 0x02014b50, kLocalSig = 0x04034b50;
constexpr size_t kMaxEntries = 1u << 20;
// Deflate cannot expand data by more than about 1032:1; a larger claim is a lie.
constexpr uint64_t kMaxDeflateRatio = 1040;

uint16_t le16(const unsigned char* p) { return static_cast<uint16_t>(p[0] | (p[1] << 8)); }
uint32_t le32(const unsigned char* p) {
  return static_cast<uint32_t>(p[0]) | (static_cast<uint32_t>(p[1]) << 8) |
         (static_cast<uint32_t>(p[2]) << 16) | (static_cast<uint32_t>(p[3]) << 24);
}
uint64_t le64(const unsigned char* p) {
  return static_cast<uint64_t>(le32(p)) | (static_cast<uint64_t>(le32(p + 4)) << 32);
}

// Entry names are printed in errors: keep them one short printable line.
std::string printable(std::string_view s) {
  std::string out;
  for (char c : s.substr(0, 120)) out += (c >= 32 && c < 127) ? c : '?';
  if (s.size() > 120) out += "...";
  return out;
}

}  // namespace

void ZipReader::pread_exact(uint64_t offset, void* dst, size_t n) const {
  if (offset > file_size_ || n > file_size_ - offset)
    fail("{}: truncated: needs bytes {}..{} but the file has {}", path_, offset, offset + n,
         file_size_);
  auto* p = static_cast<unsigned char*>(dst);
  if (fd_ < 0) {
    if (n) std::memcpy(p, memory_.data() + offset, n);
    return;
  }
  while (n > 0) {
    size_t chunk = std::min<size_t>(n, size_t{1} << 30);
    ssize_t got = ::pread(fd_, p, chunk, static_cast<off_t>(offset));
    if (got < 0 && errno == EINTR) continue;
    if (got <= 0)
      fail("{}: read error at offset {}: {}", path_, offset,
           got < 0 ? std::strerror(errno) : "unexpected end of file");
    p += got;
    offset += static_cast<uint64_t>(got);
    n -= static_cast<size_t>(got);
  }
}

ZipReader ZipReader::open(const std::string& path) {
  ZipReader z;
  z.path_ = path;
  z.fd_ = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  if (z.fd_ < 0) fail("{}: cannot open: {}", path, std::strerror(errno));
  struct stat st {};
  if (::fstat(z.fd_, &st) != 0) fail("{}: cannot stat: {}", path, std::strerror(errno));
  if (!S_ISREG(st.st_mode)) fail("{}: not a regular file", path);
  z.file_size_ = static_cast<uint64_t>(st.st_size);
  z.parse();
  return z;
}

ZipReader ZipReader::from_bytes(std::string bytes, const std::string& name) {
  ZipReader z;
  z.path_ = name;
  z.memory_ = std::move(bytes);
  z.file_size_ = z.memory_.size();
  z.parse();
  return z;
}

void ZipReader::parse() {
  ZipReader& z = *this;
  const std::string& path = path_;
  if (z.file_size_ < 22) fail("{}: not a zip archive (only {} bytes)", path, z.file_size_);

  // End of central directory: 22 bytes plus a comment of up to 65535 bytes at the end.
  const uint64_t tail_len = std::min<uint64_t>(z.file_size_, 22 + 65535);
  std::vector<unsigned char> tail(tail_len);
  z.pread_exact(z.file_size_ - tail_len, tail.data(), tail_len);
  int64_t eocd = -1;
  for (int64_t i = static_cast<int64_t>(tail_len) - 22; i >= 0; --i) {
    if (le32(&tail[i]) == kEocdSig &&
        static_cast<uint64_t>(i) + 22 + le16(&tail[i + 20]) == tail_len) {
      eocd = i;
      break;
    }
  }
  if (eocd < 0) fail("{}: not a zip archive (no end-of-central-directory record)", path);
  const uint64_t eocd_pos = z.file_size_ - tail_len + static_cast<uint64_t>(eocd);
  const unsigned char* e = &tail[eocd];
  if (le16(e + 4) != 0 || le16(e + 6) != 0) fail("{}: multi-disk zip archives are not supported", path);
  uint64_t count = le16(e + 10), cd_size = le32(e + 12), cd_offset = le32(e + 16);

  // ZIP64: a locator just before the EOCD points to the ZIP64 end record.
  if (eocd_pos >= 20) {
    unsigned char loc[20];
    z.pread_exact(eocd_pos - 20, loc, 20);
    if (le32(loc) == kLocatorSig) {
      const uint64_t rec = le64(loc + 8);
      if (rec > eocd_pos - 20 || eocd_pos - 20 - rec < 56)
        fail("{}: ZIP64 end record offset {} is outside the archive", path, rec);
      unsigned char r[56];
      z.pread_exact(rec, r, 56);
      if (le32(r) != kEocd64Sig) fail("{}: bad ZIP64 end record signature at offset {}", path, rec);
      if (le32(r + 16) != 0 || le32(r + 20) != 0)
        fail("{}: multi-disk zip archives are not supported", path);
      count = le64(r + 32);
      cd_size = le64(r + 40);
      cd_offset = le64(r + 48);
    }
  }
  if (cd_offset > eocd_pos || cd_size > eocd_pos - cd_offset)
    fail("{}: central directory (offset {}, {} bytes) lies outside the archive", path, cd_offset,
         cd_size);
  if (count > kMaxEntries || count > cd_size / 46)
    fail("{}: implausible entry count {} for a {}-byte central directory", path, count, cd_size);

  std::vector<unsigned char> cd(cd_size);
  z.pread_exact(cd_offset, cd.data(), cd_size);
  std::unordered_set<std::string> names;
  size_t pos = 0;
  for (uint64_t i = 0; i < count; ++i) {
    if (cd_size - pos < 46 || le32(&cd[pos]) != kCentralSig)
      fail("{}: central directory entry {} at offset {} is corrupt", path, i, cd_offset + pos);
    const unsigned char* h = &cd[pos];
    const uint16_t flags = le16(h + 8);
    ZipEntry ent;
    ent.method = le16(h + 10);
    ent.crc32 = le32(h + 16);
    ent.compressed_size = le32(h + 20);
    ent.size = le32(h + 24);
    const size_t name_len = le16(h + 28), extra_len = le16(h + 30), comment_len = le16(h + 32);
    uint64_t local = le32(h + 42);
    if (cd_size - pos - 46 < name_len + extra_len + comment_len)
      fail("{}: central directory entry {} overruns the directory", path, i);
    ent.name.assign(reinterpret_cast<const char*>(h + 46), name_len);
    // ZIP64 extended information: present fields follow in a fixed order, and only for the
    // 32-bit fields that hold the 0xFFFFFFFF placeholder.
    const unsigned char* x = h + 46 + name_len;
    for (size_t k = 0; k + 4 <= extra_len;) {
      const uint16_t id = le16(x + k), len = le16(x + k + 2);
      if (k + 4 + len > extra_len) fail("{}: entry '{}': extra field overruns its header", path, printable(ent.name));
      if (id == 0x0001) {
        const unsigned char* f = x + k + 4;
        size_t left = len;
        auto take = [&](uint64_t& field) {
          if (field != 0xffffffffu) return;
          if (left < 8) fail("{}: entry '{}': ZIP64 extra field too short", path, printable(ent.name));
          field = le64(f);
          f += 8;
          left -= 8;
        };
        take(ent.size);
        take(ent.compressed_size);
        take(local);
      }
      k += 4 + len;
    }
    pos += 46 + name_len + extra_len + comment_len;

    const std::string shown = printable(ent.name);
    if (!names.insert(ent.name).second) fail("{}: duplicate entry '{}'", path, shown);
    if (flags & 0x1) fail("{}: entry '{}' is encrypted", path, shown);
    if (ent.method != 0 && ent.method != 8)
      fail("{}: entry '{}' uses compression method {} (only stored and deflate are supported)",
           path, shown, ent.method);
    if (ent.method == 0 && ent.size != ent.compressed_size)
      fail("{}: stored entry '{}' has size {} but {} bytes of data", path, shown, ent.size,
           ent.compressed_size);
    if (ent.method == 8 && ent.size / kMaxDeflateRatio > ent.compressed_size + 64)
      fail("{}: deflate entry '{}' claims {} bytes from {} (impossible ratio)", path, shown,
           ent.size, ent.compressed_size);
    // Local header: its own name/extra lengths decide where the data starts.
    unsigned char lh[30];
    if (local > z.file_size_ || z.file_size_ - local < 30)
      fail("{}: entry '{}': local header offset {} is outside the file", path, shown, local);
    z.pread_exact(local, lh, 30);
    if (le32(lh) != kLocalSig) fail("{}: entry '{}': bad local header signature at offset {}", path, shown, local);
    ent.data_offset = local + 30 + le16(lh + 26) + le16(lh + 28);
    if (ent.data_offset > cd_offset || ent.compressed_size > cd_offset - ent.data_offset)
      fail("{}: truncated or corrupt: entry '{}' data ({} bytes at offset {}) runs past the "
           "central directory at {}", path, shown, ent.compressed_size, ent.data_offset, cd_offset);
    z.entries_.push_back(std::move(ent));
  }
}

const ZipEntry* ZipReader::find(std::string_view name) const {
  for (const auto& e : entries_)
    if (e.name == name) return &e;
  return nullptr;
}

void ZipReader::inflate_range(const ZipEntry& e, uint64_t offset, void* dst, size_t n,
                              bool whole) const {
  z_stream zs{};
  if (inflateInit2(&zs, -MAX_WBITS) != Z_OK) fail("{}: zlib inflateInit failed", path_);
  struct Guard {
    z_stream* s;
    ~Guard() { inflateEnd(s); }
  } guard{&zs};
  std::vector<unsigned char> in(static_cast<size_t>(std::min<uint64_t>(e.compressed_size + 1, 1u << 18)));
  std::vector<unsigned char> skip(static_cast<size_t>(std::min<uint64_t>(offset + 1, 1u << 18)));
  uint64_t in_pos = 0, out_pos = 0;  // compressed bytes consumed, uncompressed produced
  uLong crc = crc32(0L, Z_NULL, 0);
  auto* out = static_cast<unsigned char*>(dst);
  const uint64_t end = offset + n;
  int ret = Z_OK;
  while (out_pos < end) {
    if (zs.avail_in == 0) {
      const size_t chunk = static_cast<size_t>(std::min<uint64_t>(in.size(), e.compressed_size - in_pos));
      if (chunk == 0) break;
      pread_exact(e.data_offset + in_pos, in.data(), chunk);
      in_pos += chunk;
      zs.next_in = in.data();
      zs.avail_in = static_cast<uInt>(chunk);
    }
    unsigned char* target;
    size_t room;
    if (out_pos < offset) {
      target = skip.data();
      room = static_cast<size_t>(std::min<uint64_t>(skip.size(), offset - out_pos));
    } else {
      target = out + (out_pos - offset);
      room = static_cast<size_t>(std::min<uint64_t>(end - out_pos, 1u << 30));
    }
    zs.next_out = target;
    zs.avail_out = static_cast<uInt>(room);
    ret = inflate(&zs, Z_NO_FLUSH);
    const size_t produced = room - zs.avail_out;
    if (whole) crc = crc32(crc, target, static_cast<uInt>(produced));
    out_pos += produced;
    if (ret == Z_STREAM_END) break;
    if (ret != Z_OK && !(ret == Z_BUF_ERROR && produced > 0))
      fail("{}: entry '{}': corrupt deflate data after {} bytes ({})", path_, printable(e.name),
           out_pos, zs.msg ? zs.msg : "zlib error");
  }
  if (out_pos < end)
    fail("{}: entry '{}': deflate data ends after {} of {} bytes", path_, printable(e.name),
         out_pos, e.size);
  if (whole && crc != e.crc32)
    fail("{}: entry '{}': CRC-32 mismatch (data is corrupt)", path_, printable(e.name));
}

void ZipReader::read(const ZipEntry& e, uint64_t offset, void* dst, size_t n) const {
  if (offset > e.size || n > e.size - offset)
    fail("{}: entry '{}': read of bytes {}..{} past its size {}", path_, printable(e.name),
         offset, offset + n, e.size);
  if (n == 0) return;
  if (e.method == 0) {
    pread_exact(e.data_offset + offset, dst, n);
  } else {
    inflate_range(e, offset, dst, n, false);
  }
}

void ZipReader::read_all(const ZipEntry& e, void* dst, size_t n, bool verify_crc) const {
  if (n != e.size)
    fail("{}: entry '{}' has {} bytes, destination has {}", path_, printable(e.name), e.size, n);
  if (e.method == 8) {
    if (n == 0) return;
    inflate_range(e, 0, dst, n, verify_crc);
    return;
  }
  if (!verify_crc) {
    pread_exact(e.data_offset, dst, n);
    return;
  }
  // Read and checksum in slices so the CRC runs on cache-warm data.
  auto* p = static_cast<unsigned char*>(dst);
  uLong crc = crc32(0L, Z_NULL, 0);
  for (size_t done = 0; done < n;) {
    const size_t chunk = std::min<size_t>(n - done, size_t{8} << 20);
    pread_exact(e.data_offset + done, p + done, chunk);
    crc = crc32(crc, p + done, static_cast<uInt>(chunk));
    done += chunk;
  }
  if (crc != e.crc32)
    fail("{}: entry '{}': CRC-32 mismatch (data is corrupt)", path_, printable(e.name));
}

std::string ZipReader::read_string(const ZipEntry& e, size_t max_bytes) const {
  if (e.size > max_bytes)
    fail("{}: entry '{}' is {} bytes, more than the {} allowed", path_, printable(e.name),
         e.size, max_bytes);
  std::string s(static_cast<size_t>(e.size), '\0');
  read_all(e, s.data(), s.size());
  return s;
}

ZipReader::ZipReader(ZipReader&& o) noexcept
    : path_(std::move(o.path_)), fd_(o.fd_), file_size_(o.file_size_),
      memory_(std::move(o.memory_)), entries_(std::move(o.entries_)) {
  o.fd_ = -1;
}

ZipReader& ZipReader::operator=(ZipReader&& o) noexcept {
  if (this != &o) {
    if (fd_ >= 0) ::close(fd_);
    path_ = std::move(o.path_);
    fd_ = o.fd_;
    file_size_ = o.file_size_;
    memory_ = std::move(o.memory_);
    entries_ = std::move(o.entries_);
    o.fd_ = -1;
  }
  return *this;
}

ZipReader::~ZipReader() {
  if (fd_ >= 0) ::close(fd_);
}

}  // namespace treemesh
