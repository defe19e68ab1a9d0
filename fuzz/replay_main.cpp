// Replay driver for the fuzz targets, built with any compiler (no libFuzzer): feeds each
// file named on the command line (folders: their files, recursively, sorted), every prefix
// of it at a stride of size/256 bytes, and --mutations N deterministic corruptions of it
// (byte flips, 32-bit fields set to huge values, garbage tails) through
// LLVMFuzzerTestOneInput. Every input is its own exact-size heap allocation, so under
// TREEMESH_SANITIZE an over-read by one byte is reported. A crash, a sanitizer report or an
// exception other than treemesh::Error (which the targets catch) fails the run.
// Usage: NAME_replay [--mutations N] [--seed S] FILE_OR_FOLDER...
#include <algorithm>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <memory>
#include <random>
#include <sstream>
#include <string>
#include <vector>

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size);

namespace {

namespace fs = std::filesystem;

// Runs one input from its own allocation of exactly `bytes.size()` bytes. [O(input)]
void run_one(const std::string& bytes) {
  std::unique_ptr<uint8_t[]> exact(new uint8_t[bytes.size()]);
  if (!bytes.empty()) std::memcpy(exact.get(), bytes.data(), bytes.size());
  LLVMFuzzerTestOneInput(exact.get(), bytes.size());
}

// One corruption of `b` (not empty), chosen by rng. [O(size)]
std::string mutate(std::string b, std::mt19937_64& rng) {
  switch (rng() % 4) {
    case 0:  // flip a few bits anywhere
      for (int k = 0, n = 1 + int(rng() % 4); k < n; ++k) b[rng() % b.size()] ^= char(1u << (rng() % 8));
      break;
    case 1:  // the same near either end, where headers and directories live
      for (int k = 0, n = 1 + int(rng() % 4); k < n; ++k) {
        const size_t span = std::min<size_t>(b.size(), 256);
        const size_t at = (rng() & 1) ? rng() % span : b.size() - 1 - rng() % span;
        b[at] = char(rng());
      }
      break;
    case 2:  // a 32-bit field set to a huge or negative value
      if (b.size() >= 4) {
        const uint32_t v = (rng() & 1) ? 0xFFFFFFF0u + uint32_t(rng() % 16) : 0x7FFFFFFFu;
        std::memcpy(&b[rng() % (b.size() - 3)], &v, 4);
      }
      break;
    default:  // keep a prefix, append garbage
      b.resize(rng() % b.size());
      for (size_t k = 0, n = rng() % 64; k < n; ++k) b += char(rng());
      break;
  }
  return b;
}

std::string slurp(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::ostringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

}  // namespace

int main(int argc, char** argv) {
  long mutations = 0;
  uint64_t seed = 1;
  std::vector<fs::path> files;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--mutations" && i + 1 < argc) {
      mutations = std::strtol(argv[++i], nullptr, 10);
    } else if (a == "--seed" && i + 1 < argc) {
      seed = std::strtoull(argv[++i], nullptr, 10);
    } else if (fs::is_directory(a)) {
      for (const auto& e : fs::recursive_directory_iterator(a))
        if (e.is_regular_file()) files.push_back(e.path());
    } else if (fs::is_regular_file(a)) {
      files.push_back(a);
    } else {
      std::fprintf(stderr, "%s: no such file or folder: %s\n", argv[0], a.c_str());
      return 2;
    }
  }
  std::sort(files.begin(), files.end());
  if (files.empty()) {
    std::fprintf(stderr, "usage: %s [--mutations N] [--seed S] FILE_OR_FOLDER...\n", argv[0]);
    return 2;
  }
  size_t inputs = 0;
  for (size_t f = 0; f < files.size(); ++f) {
    const std::string bytes = slurp(files[f]);
    run_one(bytes);
    ++inputs;
    const size_t stride = std::max<size_t>(1, bytes.size() / 256);
    for (size_t n = 0; n < bytes.size(); n += stride, ++inputs) run_one(bytes.substr(0, n));
    std::mt19937_64 rng(seed * 1000003 + f);
    for (long m = 0; m < mutations && !bytes.empty(); ++m, ++inputs) run_one(mutate(bytes, rng));
  }
  std::printf("%s: %zu inputs from %zu files, no crash\n", fs::path(argv[0]).filename().c_str(), inputs,
              files.size());
  return 0;
}
