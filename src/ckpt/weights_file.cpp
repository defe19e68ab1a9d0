// .tmw writer (streaming temp file + fsync + rename) and reader (pread into caller memory).
#include "treemesh/util/json_limits.hpp"
#include "treemesh/ckpt/weights_file.hpp"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>
#include <zlib.h>

#include <cerrno>
#include <cstring>
#include <unordered_map>
#include <unordered_set>

#include "treemesh/error.hpp"
#include "treemesh/util/file_io.hpp"
#include "treemesh/util/byte_reader.hpp"

namespace treemesh {
namespace {

constexpr char kMagic[8] = {'T', 'M', 'W', '1', '\r', '\n', '\x1a', '\n'};
constexpr uint64_t kAlign = 64;
constexpr uint64_t kMaxMetaBytes = uint64_t{64} << 20;  // config + table cap
constexpr uint32_t kMaxTensors = 1u << 20;

uint64_t align_up(uint64_t x) { return (x + kAlign - 1) / kAlign * kAlign; }
uint32_t crc_of(const void* p, size_t n, uint32_t seed = 0) {
  uLong c = seed;
  auto* b = static_cast<const Bytef*>(p);
  while (n > 0) {  // zlib takes uInt lengths
    const size_t chunk = std::min<size_t>(n, 1u << 30);
    c = crc32(c, b, static_cast<uInt>(chunk));
    b += chunk;
    n -= chunk;
  }
  return static_cast<uint32_t>(c);
}

void put(std::string& s, uint64_t v, int bytes) {
  for (int k = 0; k < bytes; ++k) s += static_cast<char>((v >> (8 * k)) & 0xff);
}

std::string encode_table(const std::vector<WeightsTensor>& ts) {
  std::string t;
  for (const auto& w : ts) {
    put(t, w.name.size(), 4);
    t += w.name;
    put(t, static_cast<uint64_t>(w.dtype), 1);
    put(t, w.shape.size(), 1);
    put(t, 0, 2);
    for (int64_t d : w.shape) put(t, static_cast<uint64_t>(d), 8);
    put(t, w.offset, 8);
    put(t, w.bytes, 8);
    put(t, w.crc32, 4);
  }
  return t;
}

std::string encode_header(uint32_t count, uint64_t json_bytes, uint64_t table_bytes,
                          uint64_t data_offset, uint64_t file_size, uint32_t meta_crc) {
  std::string h(kMagic, 8);
  put(h, kWeightsFormatVersion, 4);
  put(h, count, 4);
  put(h, json_bytes, 8);
  put(h, table_bytes, 8);
  put(h, data_offset, 8);
  put(h, file_size, 8);
  put(h, meta_crc, 4);
  put(h, 0, 8);
  put(h, crc_of(h.data(), h.size()), 4);
  return h;
}


}  // namespace

bool is_weights_file(const std::string& path) {
  try {
    const ReadOnlyFile f = ReadOnlyFile::open(path);
    char m[8];
    return f.read_at(0, m, 8) && std::memcmp(m, kMagic, 8) == 0;
  } catch (const Error&) {
    return false;
  }
}

// ---- writer ----

WeightsWriter::WeightsWriter(const std::string& path, const nlohmann::json& config,
                             std::vector<WeightsTensor> tensors)
    : path_(path), out_(path), tensors_(std::move(tensors)) {
  config_ = config.dump();
  std::unordered_set<std::string> names;
  uint64_t offset = 0;
  for (auto& t : tensors_) {
    if (!names.insert(t.name).second) fail("{}: duplicate tensor name '{}'", path_, t.name);
    if (t.shape.size() > 255) fail("{}: tensor '{}' has {} dimensions", path_, t.name, t.shape.size());
    t.offset = offset;
    t.bytes = static_cast<uint64_t>(shape_numel(t.shape)) * static_cast<uint64_t>(dtype_size(t.dtype));
    t.crc32 = 0;
    offset = align_up(offset + t.bytes);
  }
  table_bytes_ = encode_table(tensors_).size();
  data_offset_ = align_up(64 + config_.size() + table_bytes_);
  file_size_ = data_offset_ + offset;
}

void WeightsWriter::write_next(const void* data, size_t bytes) {
  if (finished_ || next_ >= tensors_.size()) fail("{}: write_next past the last tensor", path_);
  WeightsTensor& t = tensors_[next_];
  if (bytes != t.bytes)
    fail("{}: tensor '{}' ({} x {}) is {} bytes, got {}", path_, t.name, shape_string(t.shape),
         dtype_name(t.dtype), t.bytes, bytes);
  out_.write_at(data_offset_ + t.offset, data, bytes);
  t.crc32 = crc_of(data, bytes);
  ++next_;
}

void WeightsWriter::finish() {
  if (finished_) return;
  if (next_ != tensors_.size())
    fail("{}: finish() after {} of {} tensors", path_, next_, tensors_.size());
  const std::string table = encode_table(tensors_);
  const uint32_t meta_crc = crc_of(table.data(), table.size(), crc_of(config_.data(), config_.size()));
  std::string head = encode_header(static_cast<uint32_t>(tensors_.size()), config_.size(),
                                   table.size(), data_offset_, file_size_, meta_crc);
  head += config_;
  head += table;
  out_.write_at(0, head.data(), head.size());
  out_.resize(file_size_);  // tail padding of the last tensor
  out_.commit();
  finished_ = true;
}

WeightsWriter::~WeightsWriter() = default;

// ---- reader ----

struct WeightsFile::Impl {
  std::string path;
  ReadOnlyFile file;
  uint32_t version = 0;
  uint64_t file_size = 0, data_offset = 0;
  nlohmann::json config;
  std::vector<WeightsTensor> tensors;
  std::unordered_map<std::string, size_t> by_name;
  bool verify_crc = true;
};

WeightsFile::WeightsFile() = default;
WeightsFile::WeightsFile(WeightsFile&&) noexcept = default;
WeightsFile& WeightsFile::operator=(WeightsFile&&) noexcept = default;
WeightsFile::~WeightsFile() = default;

WeightsFile WeightsFile::open(const std::string& path) {
  auto impl = std::make_unique<Impl>();
  impl->path = path;
  impl->file = ReadOnlyFile::open(path);
  const uint64_t size = impl->file.size();
  unsigned char h[64];
  if (size < 8 || !impl->file.read_at(0, h, 8) || std::memcmp(h, kMagic, 8) != 0)
    fail("{}: not a treemesh weights file (bad magic)", path);
  if (size < 64 || !impl->file.read_at(0, h, 64)) fail("{}: truncated: header needs 64 bytes, file has {}", path, size);
  // Header: magic, u32 version, u32 tensors, u64 config bytes, u64 table bytes, u64 data
  // offset, u64 file size, u32 config/table CRC, 8 reserved bytes, u32 header CRC.
  ByteReader hr(std::string_view(reinterpret_cast<const char*>(h), 64), path);
  hr.skip(8, "header");
  impl->version = hr.u32("header");
  if (impl->version != kWeightsFormatVersion)
    fail("{}: format version {} is not supported (this build reads version {})", path, impl->version,
         kWeightsFormatVersion);
  const uint64_t count = hr.u32("header"), json_bytes = hr.u64("header"), table_bytes = hr.u64("header");
  impl->data_offset = hr.u64("header");
  impl->file_size = hr.u64("header");
  const uint32_t meta_crc = hr.u32("header");
  hr.skip(8, "header");
  if (crc_of(h, 60) != hr.u32("header")) fail("{}: header checksum mismatch (corrupt header)", path);
  if (impl->file_size != size)
    fail("{}: truncated or padded: header says {} bytes, file has {}", path, impl->file_size, size);
  if (count > kMaxTensors || json_bytes > kMaxMetaBytes || table_bytes > kMaxMetaBytes ||
      64 + json_bytes + table_bytes > impl->data_offset || impl->data_offset > size || impl->data_offset % kAlign)
    fail("{}: corrupt header (config {} bytes, table {} bytes, data at {})", path, json_bytes, table_bytes,
         impl->data_offset);
  std::vector<char> meta(static_cast<size_t>(json_bytes + table_bytes));  // exact size: see zip_reader.cpp
  if (!impl->file.read_at(64, meta.data(), meta.size())) fail("{}: cannot read config and table", path);
  if (crc_of(meta.data(), meta.size()) != meta_crc)
    fail("{}: config/table checksum mismatch (corrupt file)", path);
  impl->config = parse_untrusted_json(std::string_view(meta.data(), static_cast<size_t>(json_bytes)), path + ": config");
  // Table, per tensor: u32 name bytes, name, u8 dtype, u8 dimensions, 2 reserved bytes,
  // u64 sizes[dimensions], u64 data offset, u64 bytes, u32 CRC.
  ByteReader t(std::string_view(meta.data() + json_bytes, static_cast<size_t>(table_bytes)), path, 64 + json_bytes);
  const uint64_t data_bytes = size - impl->data_offset;
  for (uint64_t i = 0; i < count; ++i) {
    WeightsTensor w;
    const uint32_t name_len = t.u32("tensor table");
    w.name.assign(t.bytes(name_len, "tensor table"));
    const uint64_t dt = t.u8("tensor table");
    const size_t ndim = t.u8("tensor table");
    t.skip(2, "tensor table");
    if (dt > static_cast<uint64_t>(DType::Bool)) fail("{}: tensor '{}' has unknown dtype code {}", path, w.name, dt);
    w.dtype = static_cast<DType>(dt);
    for (size_t d = 0; d < ndim; ++d) w.shape.push_back(static_cast<int64_t>(t.u64("tensor table")));
    w.offset = t.u64("tensor table");
    w.bytes = t.u64("tensor table");
    w.crc32 = t.u32("tensor table");
    int64_t numel;
    try {
      numel = shape_numel(w.shape);
    } catch (const Error& e) {
      fail("{}: tensor '{}': {}", path, w.name, e.what());
    }
    if (static_cast<uint64_t>(numel) > data_bytes ||
        static_cast<uint64_t>(numel) * static_cast<uint64_t>(dtype_size(w.dtype)) != w.bytes)
      fail("{}: tensor '{}' shape {} does not match its {} bytes", path, w.name, shape_string(w.shape), w.bytes);
    if (w.offset > data_bytes || w.bytes > data_bytes - w.offset)
      fail("{}: truncated: tensor '{}' ({} bytes at {}) runs past the end of the file", path, w.name, w.bytes,
           impl->data_offset + w.offset);
    if (!impl->by_name.emplace(w.name, impl->tensors.size()).second)
      fail("{}: duplicate tensor name '{}'", path, w.name);
    impl->tensors.push_back(std::move(w));
  }
  if (!t.at_end()) t.error("{} trailing bytes in the tensor table", t.remaining());
  WeightsFile f;
  f.impl_ = std::move(impl);
  return f;
}

const std::string& WeightsFile::path() const { return impl_->path; }
uint32_t WeightsFile::version() const { return impl_->version; }
const nlohmann::json& WeightsFile::config() const { return impl_->config; }
const std::vector<WeightsTensor>& WeightsFile::tensors() const { return impl_->tensors; }
uint64_t WeightsFile::file_size() const { return impl_->file_size; }
void WeightsFile::set_verify_crc(bool on) { impl_->verify_crc = on; }

const WeightsTensor* WeightsFile::find(const std::string& name) const {
  auto it = impl_->by_name.find(name);
  return it == impl_->by_name.end() ? nullptr : &impl_->tensors[it->second];
}

void WeightsFile::read_tensor(const WeightsTensor& t, void* dst, size_t bytes) const {
  if (bytes != t.bytes)
    fail("{}: tensor '{}' is {} bytes, destination has {}", impl_->path, t.name, t.bytes, bytes);
  auto* p = static_cast<unsigned char*>(dst);
  uint32_t c = 0;
  for (size_t done = 0; done < bytes;) {  // read + checksum in cache-sized slices
    const size_t chunk = std::min<size_t>(bytes - done, size_t{8} << 20);
    if (!impl_->file.read_at(impl_->data_offset + t.offset + done, p + done, chunk))
      fail("{}: read error in tensor '{}': {}", impl_->path, t.name, std::strerror(errno));
    if (impl_->verify_crc) c = crc_of(p + done, chunk, c);
    done += chunk;
  }
  if (impl_->verify_crc && c != t.crc32) fail("{}: checksum mismatch in tensor '{}' (corrupt data)", impl_->path, t.name);
}

}  // namespace treemesh
