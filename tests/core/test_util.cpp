#include "test_util.hpp"

#include <poll.h>
#include <sys/mman.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <csignal>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <random>
#include <stdexcept>

#include "treemesh_build_paths.h"

namespace treemesh::test {

std::string shared_dir() { return TREEMESH_SHARED_DIR; }
std::string fixtures_dir() { return TREEMESH_TEST_DATA; }
std::string cli() { return TREEMESH_CLI; }
std::string build_dir() { return TREEMESH_BUILD_DIR; }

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

int run_and_signal_at_line(const std::string& cmd, const std::string& marker, int sig, int seconds,
                           std::string* output) {
  int fds[2];
  if (::pipe(fds) != 0) return -1;
  const pid_t pid = ::fork();
  if (pid < 0) return -1;
  if (pid == 0) {  // exec: the signal reaches the command itself, not a shell around it
    ::dup2(fds[1], 1), ::dup2(fds[1], 2), ::close(fds[0]), ::close(fds[1]);
    const std::string line = "exec " + cmd;
    ::execl("/bin/sh", "sh", "-c", line.c_str(), static_cast<char*>(nullptr));
    ::_exit(127);
  }
  ::close(fds[1]);
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(seconds);
  std::string out;
  size_t scanned = 0;  // out[0, scanned) holds no complete line with the marker
  bool signalled = false, timed_out = false;
  for (;;) {
    const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(deadline - std::chrono::steady_clock::now());
    if (!signalled && left.count() <= 0) {
      timed_out = true;
      ::kill(pid, SIGKILL);
      signalled = true;
    }
    pollfd p{fds[0], POLLIN, 0};
    const int ready = ::poll(&p, 1, signalled ? 1000 : int(std::max<int64_t>(1, left.count())));
    if (ready < 0) break;
    if (ready == 0) continue;
    char buf[4096];
    const ssize_t n = ::read(fds[0], buf, sizeof buf);
    if (n <= 0) break;  // end of output: the command closed it or exited
    out.append(buf, size_t(n));
    for (size_t nl; !signalled && (nl = out.find('\n', scanned)) != std::string::npos; scanned = nl + 1)
      if (out.substr(scanned, nl - scanned).find(marker) != std::string::npos) {
        ::kill(pid, sig);
        signalled = true;
      }
  }
  ::close(fds[0]);
  int st = 0;
  ::waitpid(pid, &st, 0);
  if (output) *output = out;
  if (timed_out) return -1;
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
