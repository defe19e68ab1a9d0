// safetensors reader (validated header, pread into caller memory) and streaming writer
// (temp file + fsync + rename); see safetensors_file.hpp.
#include "treemesh/ckpt/safetensors_file.hpp"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <unordered_set>

#include <nlohmann/json.hpp>

#include "treemesh/error.hpp"
#include "treemesh/util/file_io.hpp"
#include "treemesh/util/json_limits.hpp"
#include "treemesh/util/printable.hpp"
#include "treemesh/util/safetensors_writer.hpp"

namespace treemesh {
namespace {



// The first name the header's top-level object holds twice, or "". A JSON parser keeps one
// of the two silently (nlohmann the last), so a file with an int8 and a bf16 entry for one
// weight would load whichever came second; the file is refused instead. A second, flat SAX
// pass over the header (depth-limited already by the first). [O(header)]
struct TopLevelKeys {
  using json = nlohmann::json;
  int depth = 0;
  std::unordered_set<std::string> seen;
  std::string duplicate;
  bool null() { return true; }
  bool boolean(bool) { return true; }
  bool number_integer(json::number_integer_t) { return true; }
  bool number_unsigned(json::number_unsigned_t) { return true; }
  bool number_float(json::number_float_t, const std::string&) { return true; }
  bool string(std::string&) { return true; }
  bool binary(json::binary_t&) { return true; }
  bool start_object(std::size_t) { return ++depth, true; }
  bool end_object() { return --depth, true; }
  bool start_array(std::size_t) { return ++depth, true; }
  bool end_array() { return --depth, true; }
  bool key(std::string& k) {
    if (depth != 1 || seen.insert(k).second) return true;
    duplicate = k;
    return false;  // stops the pass
  }
  bool parse_error(std::size_t, const std::string&, const nlohmann::detail::exception&) { return false; }
};

std::string duplicate_top_level_key(const std::string& text) {
  TopLevelKeys keys;
  nlohmann::json::sax_parse(text, &keys, nlohmann::json::input_format_t::json, false);
  return keys.duplicate;
}

// A header number that must be a non-negative integer (JSON also has -1, 2.5 and 1e3, and a
// negative or fractional offset must not be cast into a valid-looking one). [O(1)]
uint64_t header_uint(const nlohmann::json& v, const std::string& path, const std::string& name, const char* field) {
  if (v.is_number_unsigned()) return v.get<uint64_t>();
  if (v.is_number_integer() && v.get<int64_t>() >= 0) return static_cast<uint64_t>(v.get<int64_t>());
  fail("{}: tensor '{}': {} holds {}, not a non-negative integer", path, name, field, printable(v.dump(), 40));
}

// One header entry, checked on its own (the ranges are checked together later). [O(ndim)]
SafetensorsTensor parse_entry(const std::string& path, const std::string& name, const nlohmann::json& e) {
  const std::string shown = printable(name, 200);
  if (!e.is_object()) fail("{}: tensor '{}' is described by {}, not an object", path, shown, e.type_name());
  for (const auto& [k, v] : e.items())
    if (k != "dtype" && k != "shape" && k != "data_offsets")
      fail("{}: tensor '{}' has an unknown field '{}'", path, shown, printable(k, 40));
  if (!e.contains("dtype") || !e["dtype"].is_string()) fail("{}: tensor '{}' has no dtype string", path, shown);
  if (!e.contains("shape") || !e["shape"].is_array()) fail("{}: tensor '{}' has no shape array", path, shown);
  if (!e.contains("data_offsets") || !e["data_offsets"].is_array() || e["data_offsets"].size() != 2)
    fail("{}: tensor '{}' has no data_offsets [begin, end]", path, shown);
  SafetensorsTensor t;
  t.name = name;
  const std::string dt = e["dtype"].get<std::string>();
  const auto d = dtype_from_safetensors(dt);
  if (!d) fail("{}: tensor '{}' has dtype '{}', which treemesh does not read", path, shown, printable(dt, 20));
  t.dtype = *d;
  if (e["shape"].size() > 64) fail("{}: tensor '{}' has {} dimensions", path, shown, e["shape"].size());
  for (const auto& s : e["shape"]) {
    const uint64_t v = header_uint(s, path, shown, "shape");
    if (v > uint64_t(INT64_MAX)) fail("{}: tensor '{}' has a dimension of {}", path, shown, v);
    t.shape.push_back(static_cast<int64_t>(v));
  }
  t.begin = header_uint(e["data_offsets"][0], path, shown, "data_offsets");
  t.end = header_uint(e["data_offsets"][1], path, shown, "data_offsets");
  if (t.end < t.begin) fail("{}: tensor '{}' ends (byte {}) before it begins (byte {})", path, shown, t.end, t.begin);
  uint64_t numel;
  try {
    numel = static_cast<uint64_t>(shape_numel(t.shape));
  } catch (const Error& err) {
    fail("{}: tensor '{}': {}", path, shown, err.what());
  }
  const uint64_t size = static_cast<uint64_t>(dtype_size(t.dtype));
  if (numel > UINT64_MAX / size || numel * size != t.end - t.begin)
    fail("{}: tensor '{}' ({} {}) needs {} bytes, its data_offsets give {}", path, shown, dt, shape_string(t.shape),
         numel > UINT64_MAX / size ? std::string("more than 2^64") : std::to_string(numel * size), t.end - t.begin);
  return t;
}

}  // namespace

bool looks_like_safetensors(const unsigned char* head, size_t n) {
  if (n < 9) return false;
  uint64_t len = 0;
  for (int i = 7; i >= 0; --i) len = (len << 8) | head[i];
  return len >= 2 && len <= kMaxSafetensorsHeader && head[8] == '{';
}

// ---- reader ----

struct SafetensorsFile::Impl {
  std::string path;
  ReadOnlyFile file;
  uint64_t file_size = 0, header_bytes = 0;
  std::map<std::string, std::string> metadata;
  std::vector<SafetensorsTensor> tensors;
  std::map<std::string, size_t> by_name;
};

SafetensorsFile::SafetensorsFile() = default;
SafetensorsFile::SafetensorsFile(SafetensorsFile&&) noexcept = default;
SafetensorsFile& SafetensorsFile::operator=(SafetensorsFile&&) noexcept = default;
SafetensorsFile::~SafetensorsFile() = default;

SafetensorsFile SafetensorsFile::open(const std::string& path) {
  auto impl = std::make_unique<Impl>();
  impl->path = path;
  impl->file = ReadOnlyFile::open(path);
  const uint64_t size = impl->file.size();
  impl->file_size = size;
  unsigned char h[8];
  if (size < 8 || !impl->file.read_at(0, h, 8))
    fail("{}: truncated: a safetensors file starts with an 8-byte header length, the file has {} bytes", path, size);
  uint64_t n = 0;
  for (int i = 7; i >= 0; --i) n = (n << 8) | h[i];
  if (n > kMaxSafetensorsHeader) fail("{}: header length {} is over the {} MiB limit (not a safetensors file?)", path, n, kMaxSafetensorsHeader >> 20);
  if (n > size - 8) fail("{}: truncated: the header claims {} bytes, the file has {} after the length", path, n, size - 8);
  impl->header_bytes = n;
  std::string text(static_cast<size_t>(n), '\0');  // n <= the file size and the cap
  if (!impl->file.read_at(8, text.data(), text.size())) fail("{}: cannot read the header", path);
  if (text.empty() || text[0] != '{') fail("{}: the header does not start with '{{' (not a safetensors file)", path);
  const nlohmann::json j = parse_untrusted_json(text, path + ": header");
  if (!j.is_object()) fail("{}: the header is a JSON {}, not an object", path, j.type_name());
  if (const std::string dup = duplicate_top_level_key(text); !dup.empty())
    fail("{}: the header lists tensor '{}' twice (which copy is meant?)", path, printable(dup, 200));
  for (const auto& [k, v] : j.items()) {
    if (k == "__metadata__") {
      if (!v.is_object()) fail("{}: __metadata__ is a JSON {}, not an object", path, v.type_name());
      for (const auto& [mk, mv] : v.items()) {
        if (!mv.is_string()) fail("{}: __metadata__ value '{}' is a JSON {}, not a string", path, printable(mk, 80), mv.type_name());
        impl->metadata[mk] = mv.get<std::string>();
      }
      continue;
    }
    impl->tensors.push_back(parse_entry(path, k, v));
  }
  // The ranges must tile the data exactly: no overlap (two tensors sharing bytes), no gap
  // (hidden bytes) and nothing after the last tensor.
  std::sort(impl->tensors.begin(), impl->tensors.end(), [](const SafetensorsTensor& a, const SafetensorsTensor& b) {
    return a.begin != b.begin ? a.begin < b.begin : a.end < b.end;
  });
  const uint64_t data = size - 8 - n;
  uint64_t at = 0;
  for (const auto& t : impl->tensors) {
    if (t.begin < at)
      fail("{}: tensor '{}' (bytes {}..{}) overlaps the tensor before it (which ends at {})", path, printable(t.name, 200),
           t.begin, t.end, at);
    if (t.begin > at) fail("{}: bytes {}..{} of the data belong to no tensor (a gap before '{}')", path, at, t.begin, printable(t.name, 200));
    if (t.end > data)
      fail("{}: truncated: tensor '{}' ends at byte {} of the data, the file holds {}", path, printable(t.name, 200), t.end, data);
    at = t.end;
  }
  if (at != data) fail("{}: {} bytes after the last tensor belong to no tensor", path, data - at);
  for (size_t i = 0; i < impl->tensors.size(); ++i) impl->by_name.emplace(impl->tensors[i].name, i);
  SafetensorsFile f;
  f.impl_ = std::move(impl);
  return f;
}

const std::string& SafetensorsFile::path() const { return impl_->path; }
uint64_t SafetensorsFile::file_size() const { return impl_->file_size; }
uint64_t SafetensorsFile::header_bytes() const { return impl_->header_bytes; }
const std::map<std::string, std::string>& SafetensorsFile::metadata() const { return impl_->metadata; }
const std::vector<SafetensorsTensor>& SafetensorsFile::tensors() const { return impl_->tensors; }

const SafetensorsTensor* SafetensorsFile::find(const std::string& name) const {
  auto it = impl_->by_name.find(name);
  return it == impl_->by_name.end() ? nullptr : &impl_->tensors[it->second];
}

void SafetensorsFile::read_tensor(const SafetensorsTensor& t, void* dst, size_t bytes) const {
  if (bytes != t.bytes()) fail("{}: tensor '{}' is {} bytes, destination has {}", impl_->path, t.name, t.bytes(), bytes);
  if (!impl_->file.read_at(8 + impl_->header_bytes + t.begin, dst, bytes))
    fail("{}: read error in tensor '{}': {}", impl_->path, t.name, errno ? std::strerror(errno) : "file shrank");
}

// ---- writer ----

SafetensorsWriter::SafetensorsWriter(const std::string& path, const std::vector<Spec>& tensors,
                                     const std::map<std::string, std::string>& metadata)
    : path_(path), out_(path) {
  std::vector<SafetensorsHeaderEntry> specs;
  for (const auto& t : tensors) {
    specs.push_back({t.name, t.dtype, t.shape});
    sizes_.push_back(static_cast<uint64_t>(shape_numel(t.shape)) * static_cast<uint64_t>(dtype_size(t.dtype)));
    names_.push_back(t.name);
  }
  const std::string header = encode_safetensors_header(specs, metadata);  // checks names
  out_.append(header.data(), header.size());
}

void SafetensorsWriter::write_next(const void* data, size_t bytes) {
  if (finished_ || next_ >= sizes_.size()) fail("{}: write_next past the last tensor", path_);
  if (bytes != sizes_[next_]) fail("{}: tensor '{}' is {} bytes, got {}", path_, names_[next_], sizes_[next_], bytes);
  out_.append(data, bytes);
  ++next_;
}

void SafetensorsWriter::finish() {
  if (finished_) return;
  if (next_ != sizes_.size()) fail("{}: finish() after {} of {} tensors", path_, next_, sizes_.size());
  out_.commit();
  finished_ = true;
}

SafetensorsWriter::~SafetensorsWriter() = default;

}  // namespace treemesh
