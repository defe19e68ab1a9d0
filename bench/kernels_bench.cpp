// Decode GEMV bandwidth per ISA against the machine's plain memory read, torch-free:
//   kernels_bench [threads=2] [footprint MiB=512] [inputs=1] [isa: only this one]
// Each matrix shape is stored in enough copies to fill the footprint (beyond the caches, as
// decoding a whole model streams its weights from memory), and each timed pass runs the
// GEMV once per copy. GB/s counts the weight bytes; rows/s the output rows per second.
#include <omp.h>

#include <algorithm>
#include <chrono>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <vector>

#include "treemesh/kernels/gemv.hpp"
#include "treemesh/kernels/isa.hpp"

namespace {

using Clock = std::chrono::steady_clock;
int g_threads = 2;

void split(int64_t rows, void* ctx, void (*body)(void*, int64_t, int64_t)) {
  treemesh::split_rows_parallel(rows, g_threads, 8, ctx, body);
}

// The best of `reps` timings of fn(), in seconds. [O(reps) calls]
template <class Fn>
double best_seconds(int reps, Fn fn) {
  double best = 1e30;
  for (int r = 0; r < reps; ++r) {
    const auto t0 = Clock::now();
    fn();
    best = std::min(best, std::chrono::duration<double>(Clock::now() - t0).count());
  }
  return best;
}

// The plain read: every 8-byte word of buf summed by g_threads threads, each reading its
// share as 8 interleaved streams (as the GEMVs read 8 rows at a time; one stream is
// latency-bound here and reads slower than the GEMVs). [O(bytes)]
double plain_read_gbps(const std::vector<uint64_t>& buf) {
  volatile uint64_t sink = 0;
  const double s = best_seconds(5, [&] {
    uint64_t total = 0;
    const uint64_t* p = buf.data();
    const int64_t words = int64_t(buf.size());
#pragma omp parallel num_threads(g_threads) reduction(+ : total)
    {
      const int t = omp_get_thread_num(), m = omp_get_num_threads();
      const int64_t b = words * t / m / 64 * 64, e = words * (t + 1) / m / 64 * 64, part = (e - b) / 8;
      for (int64_t i = 0; i < part; i += 8)
        for (int k = 0; k < 8; ++k) {
          const uint64_t* q = p + b + k * part + i;
          total += (q[0] ^ q[1]) + (q[2] ^ q[3]) + (q[4] ^ q[5]) + (q[6] ^ q[7]);
        }
    }
    sink = total;
  });
  (void)sink;
  return double(buf.size() * 8) / s / 1e9;
}

struct Shape {
  int64_t out, in;
};

// One dtype ("fp32", "bf16", "int8") and shape on the active ISA: GB/s of weights and rows/s.
void bench_gemv(const char* dtype, Shape sh, int64_t footprint, int64_t n, double read_gbps) {
  const bool int8 = !std::strcmp(dtype, "int8"), bf16 = !std::strcmp(dtype, "bf16");
  const int64_t es = int8 ? 1 : bf16 ? 2 : 4, bytes = sh.out * sh.in * es;
  const int64_t copies = std::max<int64_t>(1, footprint / bytes);
  std::vector<uint8_t> W(size_t(copies * bytes));
  // weights in +-[0.5, 1): normal numbers (denormal operands would time the FPU's slow path)
  for (size_t i = 0; i < W.size(); ++i) W[i] = uint8_t((i * 2654435761u) >> 13);
  if (!int8)
    for (size_t i = 0; i < W.size(); i += size_t(es)) W[i + size_t(es) - 1] = (W[i + size_t(es) - 1] & 0x80) | 0x3f;
  std::vector<uint16_t> x16(size_t(n * sh.in), 0x3f80);  // 1.0 in bf16
  std::vector<float> x32(size_t(n * sh.in), 1.f), scale(size_t(sh.out), 0.01f);
  std::vector<int32_t> row_sum(size_t(sh.out), 0);
  std::vector<uint8_t> y(size_t(n * sh.out * 4));
  auto pass = [&] {
    for (int64_t c = 0; c < copies; ++c) {
      const uint8_t* w = W.data() + c * bytes;
      if (int8) {
        treemesh::GemvInt8Part p{reinterpret_cast<const int8_t*>(w), scale.data(), row_sum.data(), nullptr, y.data(),
                                 sh.out};
        treemesh::gemv_int8_parts(&p, 1, x16.data(), sh.in, split, n);
      } else {
        treemesh::GemvPart p{w, nullptr, y.data(), sh.out};
        treemesh::gemv_parts(&p, 1, bf16 ? static_cast<const void*>(x16.data()) : x32.data(), sh.in, bf16, split, n);
      }
    }
  };
  pass();  // warm: page faults, thread start
  const double s = best_seconds(5, pass);
  const double gbps = double(copies * bytes) / s / 1e9;
  std::printf("%-24s %-5s [%5lld x %5lld] n=%lld  %7.2f GB/s (%5.1f%% of read)  %8.2f Mrows/s\n",
              treemesh::gemv_kernel_name(), dtype, (long long)sh.out, (long long)sh.in, (long long)n, gbps,
              100 * gbps / read_gbps, double(copies * sh.out) / s / 1e6);
}

}  // namespace

// Plain read, then every dtype and paper-7bit shape on every ISA this CPU runs. [O(minutes)]
int main(int argc, char** argv) {
  g_threads = argc > 1 ? std::atoi(argv[1]) : 2;
  const int64_t footprint = (argc > 2 ? std::atoll(argv[2]) : 512) << 20;
  const int64_t n = argc > 3 ? std::atoll(argv[3]) : 1;
  std::vector<uint64_t> buf(size_t(footprint / 8));
  for (size_t i = 0; i < buf.size(); ++i) buf[i] = i;
  const double read = plain_read_gbps(buf);
  buf = {};
  std::printf("cpu best %s, %d threads, %lld MiB per matrix set: plain read %.2f GB/s\n",
              treemesh::isa_name(treemesh::cpu_isa()), g_threads, (long long)(footprint >> 20), read);
  const Shape shapes[] = {{3072, 1024}, {4096, 1024}, {1024, 4096}};
  for (treemesh::Isa isa : {treemesh::Isa::scalar, treemesh::Isa::avx2, treemesh::Isa::avx512, treemesh::Isa::neon}) {
    if (!treemesh::isa_supported(isa) || (argc > 4 && std::strcmp(argv[4], treemesh::isa_name(isa)))) continue;
    treemesh::ScopedIsa scope(isa);
    for (const char* dtype : {"bf16", "int8", "fp32"})
      for (Shape sh : shapes) bench_gemv(dtype, sh, footprint, n, read);
  }
  return 0;
}
