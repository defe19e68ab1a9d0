#include "test_util.hpp"

#include <sys/mman.h>
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <random>
#include <stdexcept>

namespace treemesh::test {

int run(const std::string& cmd, std::string* output) {
  std::string full = cmd + " 2>&1";
  FILE* p = popen(full.c_str(), "r");
  if (!p) return -1;
  char buf[4096];
  std::string out;
  size_t n;
  while ((n = fread(buf, 1, sizeof buf, p)) > 0) out.append(buf, n);
  int st = pclose(p);
  if (output) *output = out;
  return WIFEXITED(st) ? WEXITSTATUS(st) : 128 + WTERMSIG(st);
}

std::string temp_dir() {
  static std::mt19937_64 rng(std::random_device{}());
  auto p = std::filesystem::temp_directory_path() / ("treemesh-test-" + std::to_string(rng()));
  std::filesystem::create_directories(p);
  return p.string();
}

GuardedBytes::GuardedBytes(std::string_view bytes) : size_(bytes.size()) {
  const size_t page = size_t(::sysconf(_SC_PAGESIZE));
  const size_t data_pages = (bytes.size() + page - 1) / page;
  map_size_ = (data_pages + 1) * page;
  void* p = ::mmap(nullptr, map_size_, PROT_READ | PROT_WRITE, MAP_PRIVATE | MAP_ANONYMOUS, -1, 0);
  if (p == MAP_FAILED) throw std::runtime_error("GuardedBytes: mmap failed");
  map_ = static_cast<char*>(p);
  char* guard = map_ + data_pages * page;
  if (::mprotect(guard, page, PROT_NONE) != 0) throw std::runtime_error("GuardedBytes: mprotect failed");
  char* start = guard - bytes.size();
  if (!bytes.empty()) std::memcpy(start, bytes.data(), bytes.size());
  data_ = start;
}

GuardedBytes::~GuardedBytes() { ::munmap(map_, map_size_); }

}  // namespace treemesh::test
