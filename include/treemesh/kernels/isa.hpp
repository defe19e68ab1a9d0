#pragma once
// Which instruction set the decode kernels (kernels/gemv.hpp) run with, picked at run time:
// the CPU's best, capped by the environment variable TREEMESH_ISA=scalar|avx2|avx512|neon
// (read once; a name above what the CPU has is capped to what it has; an unknown name is
// reported once on stderr and ignored). Tests run every ISA the machine has through ScopedIsa.
namespace treemesh {

// Ordered within an architecture: x86 scalar < avx2 < avx512; aarch64 scalar < neon.
enum class Isa { scalar, avx2, avx512, neon };

// The best ISA this CPU runs: x86 avx512 = AVX-512 F+BW+VL, avx2 = AVX2+FMA+F16C; aarch64
// neon (Advanced SIMD). [O(1), cached]
Isa cpu_isa();
// True when this CPU can run the kernels of `isa` (scalar always). [O(1)]
bool isa_supported(Isa isa);
// The ISA the kernels use now: the test override if set, else cpu_isa() capped by
// TREEMESH_ISA. Never above cpu_isa(). [O(1)]
Isa active_isa();
// The ISA a TREEMESH_ISA value selects on this CPU: its name capped to cpu_isa(); null, empty
// or an unknown name (reported on stderr) select cpu_isa(). active_isa() applies it once. [O(1)]
Isa isa_for_setting(const char* value);
// "scalar", "avx2", "avx512" or "neon". [O(1)]
const char* isa_name(Isa isa);

// Sub-features, each queried separately (they select faster kernel bodies within an ISA). [O(1)]
bool cpu_has_avx512_bf16();  // vdpbf16ps
bool cpu_has_avx512_vnni();  // zmm vpdpbusd
bool cpu_has_neon_dotprod();  // sdot (Armv8.2 dotprod)

// Test-only: makes active_isa() return `isa` (capped to cpu_isa()) until the scope ends, for
// every thread; restores the previous choice. Not for concurrent use by several threads. [O(1)]
class ScopedIsa {
 public:
  explicit ScopedIsa(Isa isa);
  ~ScopedIsa();
  ScopedIsa(const ScopedIsa&) = delete;
  ScopedIsa& operator=(const ScopedIsa&) = delete;

 private:
  int previous_;
};

}  // namespace treemesh
