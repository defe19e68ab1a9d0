#pragma once
// Helpers for the checkpoint tests: fixture paths, expected.json, whole-file I/O, and a
// minimal zip writer (stored entries, optional ZIP64 records) for hand-made hostile archives.
#include <unistd.h>
#include <zlib.h>

#include <cstdint>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>
#include "test_util.hpp"

namespace ckpt_test {

inline std::string fixture(const std::string& name) {
  return treemesh::test::fixtures_dir() + "/ckpt/" + name;
}

inline std::string slurp(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  std::stringstream ss;
  ss << f.rdbuf();
  return ss.str();
}

inline void spit(const std::string& path, const std::string& bytes) {
  std::ofstream f(path, std::ios::binary | std::ios::trunc);
  f.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
}

inline const nlohmann::json& expected() {
  static const nlohmann::json j = nlohmann::json::parse(slurp(fixture("expected.json")));
  return j;
}

inline uint32_t crc(const void* p, size_t n) {
  return static_cast<uint32_t>(crc32(0L, static_cast<const Bytef*>(p), static_cast<uInt>(n)));
}

// A scratch directory unique to the test binary run.
inline std::string scratch(const std::string& name) {
  // tmpfs when there is one: some tests write hundreds of small files.
  const std::filesystem::path base = std::filesystem::is_directory("/dev/shm") ? "/dev/shm"
                                                                               : std::filesystem::temp_directory_path();
  static const struct Dir {
    std::filesystem::path path;
    ~Dir() { std::filesystem::remove_all(path); }  // removed when the test process exits
  } dir{base / ("treemesh_ckpt_test_" + std::to_string(::getpid()))};
  std::filesystem::create_directories(dir.path);
  return (dir.path / name).string();
}

inline void put16(std::string& s, uint32_t v) { s += char(v & 0xff); s += char((v >> 8) & 0xff); }
inline void put32(std::string& s, uint32_t v) { put16(s, v & 0xffff); put16(s, v >> 16); }
inline void put64(std::string& s, uint64_t v) { put32(s, uint32_t(v)); put32(s, uint32_t(v >> 32)); }

// Writes a zip archive of stored entries. With zip64, sizes and offsets go to ZIP64 extra
// fields (0xFFFFFFFF placeholders) and a ZIP64 end record + locator precede the EOCD.
inline std::string make_zip(const std::vector<std::pair<std::string, std::string>>& files, bool zip64 = false) {
  std::string out, cd;
  for (const auto& [name, data] : files) {
    const uint64_t local = out.size();
    const uint32_t c = crc(data.data(), data.size());
    put32(out, 0x04034b50); put16(out, 45); put16(out, 0); put16(out, 0); put32(out, 0);
    put32(out, c);
    put32(out, zip64 ? 0xffffffffu : uint32_t(data.size()));
    put32(out, zip64 ? 0xffffffffu : uint32_t(data.size()));
    put16(out, uint16_t(name.size())); put16(out, zip64 ? 20 : 0);
    out += name;
    if (zip64) { put16(out, 1); put16(out, 16); put64(out, data.size()); put64(out, data.size()); }
    out += data;
    put32(cd, 0x02014b50); put16(cd, 45); put16(cd, 45); put16(cd, 0); put16(cd, 0); put32(cd, 0);
    put32(cd, c);
    put32(cd, zip64 ? 0xffffffffu : uint32_t(data.size()));
    put32(cd, zip64 ? 0xffffffffu : uint32_t(data.size()));
    put16(cd, uint16_t(name.size())); put16(cd, zip64 ? 28 : 0); put16(cd, 0); put16(cd, 0);
    put16(cd, 0); put32(cd, 0);
    put32(cd, zip64 ? 0xffffffffu : uint32_t(local));
    cd += name;
    if (zip64) { put16(cd, 1); put16(cd, 24); put64(cd, data.size()); put64(cd, data.size()); put64(cd, local); }
  }
  const uint64_t cd_offset = out.size();
  out += cd;
  if (zip64) {
    const uint64_t rec = out.size();
    put32(out, 0x06064b50); put64(out, 44); put16(out, 45); put16(out, 45); put32(out, 0); put32(out, 0);
    put64(out, files.size()); put64(out, files.size()); put64(out, cd.size()); put64(out, cd_offset);
    put32(out, 0x07064b50); put32(out, 0); put64(out, rec); put32(out, 1);
  }
  put32(out, 0x06054b50); put16(out, 0); put16(out, 0);
  put16(out, zip64 ? 0xffff : uint16_t(files.size())); put16(out, zip64 ? 0xffff : uint16_t(files.size()));
  put32(out, zip64 ? 0xffffffffu : uint32_t(cd.size()));
  put32(out, zip64 ? 0xffffffffu : uint32_t(cd_offset));
  put16(out, 0);
  return out;
}

}  // namespace ckpt_test
