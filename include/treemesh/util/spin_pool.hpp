#pragma once
// A small pool of worker threads for the decode kernels' many short parallel regions (a
// decode step runs about 120 of 50-300 us each). A worker that finished a region spins
// briefly for the next one, yielding its core to any other runnable thread at every turn,
// then sleeps on a futex: the wake-up a sleeping worker needs (10-40 us on this virtual
// machine) is paid only after a pause, not at every region as with OMP_WAIT_POLICY=PASSIVE,
// and a busy machine gets the core back at once, unlike OpenMP's spinning policy (10x+
// slower beside other processes, threads.hpp). Torch-free.
#include <cstdint>

namespace treemesh {

// How long a worker spins (yielding) before it sleeps, in microseconds.
constexpr int kSpinPoolSpinMicros = 60;

// Runs body(ctx, begin, end) over [0, rows) as up to `threads` contiguous ranges of whole
// `align`-row units, as even as the units allow: the first range on the calling thread, the
// others on pool workers (created on first use, threads - 1 of them). Serial (one call over
// [0, rows)) for threads < 2, fewer than 2 * align rows, a call from inside a pool worker, or
// while another thread is using the pool. Returns when every range is done. Safe after
// fork() (the child starts a new pool). [O(1) + the body]
void spin_pool_run(int64_t rows, int threads, int64_t align, void* ctx, void (*body)(void*, int64_t, int64_t));

}  // namespace treemesh
