// Progress bar (see progress.hpp).
#include "treemesh/data/progress.hpp"

#include <unistd.h>

#include <cstdio>

#include <fmt/format.h>

namespace treemesh {

ProgressBar::ProgressBar(std::string label, int64_t total, bool enabled)
    : label_(std::move(label)), total_(total), enabled_(enabled), tty_(isatty(2)) {
  start_ = last_ = std::chrono::steady_clock::now();
}
ProgressBar::~ProgressBar() { finish(); }

void ProgressBar::add(int64_t n) {
  done_ += n;
  if (!enabled_) return;
  auto now = std::chrono::steady_clock::now();
  std::lock_guard<std::mutex> lock(mu_);
  const double since = std::chrono::duration<double>(now - last_).count();
  if (since < (tty_ ? 0.2 : 10.0)) return;
  last_ = now;
  draw(false);
}

void ProgressBar::finish() {
  if (!enabled_ || finished_) return;
  std::lock_guard<std::mutex> lock(mu_);
  finished_ = true;
  draw(true);
}

void ProgressBar::draw(bool final) {
  const int64_t done = done_.load();
  const double t = std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
  const double rate = t > 0 ? done / t : 0;
  const double frac = total_ > 0 ? double(done) / double(total_) : 1.0;
  const int width = 30, filled = int(frac * width);
  std::string bar = std::string(filled, '#') + std::string(width - filled, '.');
  std::string eta = rate > 0 && !final ? fmt::format("ETA {:.0f}s", (total_ - done) / rate)
                                       : fmt::format("in {:.1f}s", t);
  std::string line = fmt::format("{} [{}] {}/{} {:.1f}/s {}", label_, bar, done, total_, rate, eta);
  if (tty_)
    std::fprintf(stderr, "\r%s\033[K%s", line.c_str(), final ? "\n" : "");
  else
    std::fprintf(stderr, "%s\n", line.c_str());
  std::fflush(stderr);
}

}  // namespace treemesh
