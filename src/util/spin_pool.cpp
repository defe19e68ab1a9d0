// The decode kernels' worker pool (see spin_pool.hpp).
#include "treemesh/util/spin_pool.hpp"

#include <pthread.h>
#include <sched.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <mutex>
#include <thread>
#include <vector>

namespace treemesh {
namespace {

using Clock = std::chrono::steady_clock;
thread_local bool t_in_pool_worker = false;

inline void cpu_relax() {
#if defined(__x86_64__) || defined(__i386__)
  __builtin_ia32_pause();
#endif
}

// Waits until `word` differs from `seen`: spins (yielding) for kSpinPoolSpinMicros, then
// sleeps in the kernel (std::atomic::wait is a futex on Linux). [O(wait)]
template <class T>
void wait_change(const std::atomic<T>& word, T seen) {
  const auto until = Clock::now() + std::chrono::microseconds(kSpinPoolSpinMicros);
  for (int turn = 0; word.load(std::memory_order_acquire) == seen; ++turn) {
    for (int i = 0; i < 8; ++i) cpu_relax();
    if ((turn & 7) != 7) continue;
    if (Clock::now() > until) {
      while (word.load(std::memory_order_acquire) == seen) word.wait(seen, std::memory_order_acquire);
      return;
    }
    sched_yield();  // another runnable thread on this core goes first
  }
}

struct Pool {
  std::mutex busy;                      // one caller at a time
  std::atomic<uint32_t> generation{0};  // bumped per region: the workers' wake-up word
  std::atomic<int> pending{0};          // workers still in the current region
  int workers = 0;
  // the current region (written before `generation` is bumped)
  int64_t rows = 0, units = 0, align = 1;
  int parts = 1;
  void* ctx = nullptr;
  void (*body)(void*, int64_t, int64_t) = nullptr;

  // Range t of the current region's `parts` ranges. [O(1)]
  void run_range(int t) const {
    const int64_t b = std::min(rows, units * t / parts * align), e = std::min(rows, units * (t + 1) / parts * align);
    if (b < e) body(ctx, b, e);
  }

  // `seen`: the generation before the region the worker is created for, so that it joins it.
  void worker_loop(int index, uint32_t seen) {
    t_in_pool_worker = true;
    for (;;) {
      wait_change(generation, seen);
      seen = generation.load(std::memory_order_acquire);
      if (index + 1 < parts) run_range(index + 1);
      if (pending.fetch_sub(1, std::memory_order_acq_rel) == 1) pending.notify_one();
    }
  }

  void grow(int n) {  // threads live as long as the process (detached: nothing to join at exit)
    const uint32_t now = generation.load(std::memory_order_relaxed);
    for (; workers < n; ++workers) std::thread([this, i = workers, now] { worker_loop(i, now); }).detach();
  }
};

Pool* g_pool = nullptr;
std::once_flag g_atfork_once;

Pool& pool() {
  std::call_once(g_atfork_once, [] {
    // a forked child has none of the parent's workers: it starts a new pool (the old one is
    // left as it was, possibly mid-region in another thread of the parent)
    pthread_atfork(nullptr, nullptr, [] { g_pool = nullptr; });
  });
  static std::mutex create;
  std::lock_guard lock(create);
  if (!g_pool) g_pool = new Pool();  // never freed: detached workers use it until exit
  return *g_pool;
}

}  // namespace

void spin_pool_run(int64_t rows, int threads, int64_t align, void* ctx, void (*body)(void*, int64_t, int64_t)) {
  align = std::max<int64_t>(1, align);
  const int64_t units = (rows + align - 1) / align;
  const int n = int(std::min<int64_t>(threads, units));
  if (n < 2 || rows < 2 * align || t_in_pool_worker) return body(ctx, 0, rows);
  Pool& p = pool();
  std::unique_lock lock(p.busy, std::try_to_lock);
  if (!lock.owns_lock()) return body(ctx, 0, rows);  // another thread's region is running
  p.grow(n - 1);
  p.rows = rows, p.units = units, p.align = align, p.parts = n, p.ctx = ctx, p.body = body;
  p.pending.store(p.workers, std::memory_order_relaxed);
  p.generation.fetch_add(1, std::memory_order_release);
  p.generation.notify_all();
  p.run_range(0);
  for (int left = p.pending.load(std::memory_order_acquire); left != 0; left = p.pending.load(std::memory_order_acquire))
    wait_change(p.pending, left);
}

}  // namespace treemesh
