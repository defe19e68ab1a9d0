#pragma once
// Where the model runs: device names, CUDA checks and synchronization, and bf16 / fp16
// autocast for the device, written once for LibTorch 1.13 and 2.x (whose autocast API
// changed to take a device type).
#include <string>

#include <torch/types.h>

namespace treemesh {

// "cpu", "cuda" or "cuda:N" -> the device. Throws Error with the reason for anything else,
// for CUDA on a LibTorch without it or on a machine without a GPU, and for N beyond the
// GPUs present. [O(1)]
torch::Device parse_device(const std::string& name);

// Sets at::set_num_threads: `threads` when > 0, else $TREEMESH_THREADS, else every core
// (LibTorch's own default is 1 here). Call once per process before heavy work. [O(1)]
void init_torch_threads(int threads = 0);

// Whether this LibTorch was built with CUDA and sees at least one GPU. [O(1)]
bool cuda_available();

// The device's name for reports: "cpu" or "cuda:N (GPU NAME)". [O(1)]
std::string describe_device(const torch::Device& d);

// Waits for the device's queued work (a no-op on the CPU): timings on CUDA need it. [O(work)]
void synchronize(const torch::Device& d);

// The training forward's precision on `device` for a TrainConfig precision: "bf16" and
// "fp32" as they are; "auto" is bf16 on CUDA, and on the CPU whichever of a bf16 and an fp32
// GEMM at a decoder's shapes runs faster here (bf16 is several times slower than fp32 on CPUs
// without AVX512-BF16 or AMX, and faster on those that have it). Returns "bf16" or "fp32";
// *why (optional) gets the measured rates. The CPU measurement (about 0.3 s, with the current
// LibTorch threads) is made once per process. [O(1) after the first call]
std::string resolve_precision(const std::string& precision, const torch::Device& device, std::string* why = nullptr);

// GEMM rate of an [m, k] x [k, n] product in `dtype` on `device`, FLOP/s: the best of
// repeated products over about `seconds`. [O(seconds)]
double measure_gemm_rate(int64_t m, int64_t k, int64_t n, torch::ScalarType dtype, const torch::Device& device,
                         double seconds = 0.1);

// Autocast of the forward pass to `dtype` (kBFloat16, or kHalf on CUDA) on `device` while
// the scope lives; changes nothing when `on` is false. Backward follows the casts recorded.
// As torch.autocast: nesting counted, the cast cache cleared when the outermost scope ends,
// and the state before the scope restored. [O(1)]
class AutocastScope {
 public:
  AutocastScope(bool on, const torch::Device& device, torch::ScalarType dtype = torch::kBFloat16);
  ~AutocastScope();
  AutocastScope(const AutocastScope&) = delete;
  AutocastScope& operator=(const AutocastScope&) = delete;

 private:
  bool on_;
  bool cuda_;
  bool was_enabled_ = false;
  torch::ScalarType was_dtype_ = torch::kBFloat16;
};

}  // namespace treemesh
