// Run-time ISA detection and the TREEMESH_ISA cap. Portable code only: this file runs on
// every CPU, so it is compiled without any ISA flags.
#include "treemesh/kernels/isa.hpp"

#include <atomic>
#include <cstdio>
#include <cstdlib>
#include <cstring>

#if defined(__aarch64__) && defined(__linux__)
#include <sys/auxv.h>
#endif

namespace treemesh {

namespace {

#if defined(__x86_64__) || defined(__i386__)
bool x86_has(const char* what) {
  // __builtin_cpu_supports needs a literal argument: one branch per feature used here
  if (!std::strcmp(what, "avx512")) {
    return __builtin_cpu_supports("avx512f") && __builtin_cpu_supports("avx512bw") &&
           __builtin_cpu_supports("avx512vl");
  }
  if (!std::strcmp(what, "avx2")) {
    return __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma") && __builtin_cpu_supports("f16c");
  }
  if (!std::strcmp(what, "bf16")) return __builtin_cpu_supports("avx512bf16");
  if (!std::strcmp(what, "vnni")) return __builtin_cpu_supports("avx512vnni");
  return false;
}
#endif

// The CPU's best, detected once. [O(1)]
Isa detect() {
#if defined(__x86_64__) || defined(__i386__)
  if (x86_has("avx512")) return Isa::avx512;
  if (x86_has("avx2")) return Isa::avx2;
  return Isa::scalar;
#elif defined(__aarch64__)
  return Isa::neon;  // Advanced SIMD is part of every AArch64 CPU
#else
  return Isa::scalar;
#endif
}

// An ISA is "at most" another when both are of this architecture and it is not above it.
int rank(Isa isa) {
  switch (isa) {
    case Isa::scalar: return 0;
    case Isa::avx2: return 1;
    case Isa::avx512: return 2;
    case Isa::neon: return 1;
  }
  return 0;
}

// `wanted` if the CPU runs it, else the best the CPU has at or below it. [O(1)]
Isa cap(Isa wanted) {
  const Isa best = cpu_isa();
  if (wanted == best || wanted == Isa::scalar) return wanted;
  if (best == Isa::neon || wanted == Isa::neon) return Isa::scalar;  // another architecture
  return rank(wanted) < rank(best) ? wanted : best;
}

// -1: no test override; else the overriding Isa's value.
std::atomic<int> g_override{-1};

}  // namespace

Isa cpu_isa() {
  static const Isa best = detect();
  return best;
}

bool isa_supported(Isa isa) { return cap(isa) == isa; }

Isa isa_for_setting(const char* value) {
  if (!value || !*value) return cpu_isa();
  for (Isa isa : {Isa::scalar, Isa::avx2, Isa::avx512, Isa::neon})
    if (!std::strcmp(value, isa_name(isa))) return cap(isa);
  std::fprintf(stderr, "treemesh: ignoring TREEMESH_ISA=%s (not scalar, avx2, avx512 or neon)\n", value);
  return cpu_isa();
}

Isa active_isa() {
  const int o = g_override.load(std::memory_order_relaxed);
  if (o >= 0) return static_cast<Isa>(o);
  static const Isa chosen = isa_for_setting(std::getenv("TREEMESH_ISA"));
  return chosen;
}

const char* isa_name(Isa isa) {
  switch (isa) {
    case Isa::scalar: return "scalar";
    case Isa::avx2: return "avx2";
    case Isa::avx512: return "avx512";
    case Isa::neon: return "neon";
  }
  return "scalar";
}

bool cpu_has_avx512_bf16() {
#if defined(__x86_64__) || defined(__i386__)
  static const bool has = x86_has("avx512") && x86_has("bf16");
  return has;
#else
  return false;
#endif
}

bool cpu_has_avx512_vnni() {
#if defined(__x86_64__) || defined(__i386__)
  static const bool has = x86_has("avx512") && x86_has("vnni");
  return has;
#else
  return false;
#endif
}

bool cpu_has_neon_dotprod() {
#if defined(__aarch64__) && defined(__linux__) && defined(HWCAP_ASIMDDP)
  static const bool has = (getauxval(AT_HWCAP) & HWCAP_ASIMDDP) != 0;
  return has;
#else
  return false;
#endif
}

ScopedIsa::ScopedIsa(Isa isa) : previous_(g_override.exchange(static_cast<int>(cap(isa)))) {}

ScopedIsa::~ScopedIsa() { g_override.store(previous_); }

}  // namespace treemesh
