#pragma once
// A progress bar on stderr with rate and ETA: redrawn in place (at most 5 times a second)
// on a terminal, one line every 10 seconds otherwise (logs). Thread-safe.
#include <atomic>
#include <chrono>
#include <cstdint>
#include <mutex>
#include <string>

namespace treemesh {

class ProgressBar {
 public:
  ProgressBar(std::string label, int64_t total, bool enabled = true);
  ~ProgressBar();
  void add(int64_t n = 1);  // [O(1)], redraws when due
  void finish();            // final line with total time

 private:
  void draw(bool final);
  std::string label_;
  int64_t total_;
  bool enabled_, tty_, finished_ = false;
  std::atomic<int64_t> done_{0};
  std::mutex mu_;
  std::chrono::steady_clock::time_point start_, last_;
};

}  // namespace treemesh
