// Devices and autocast for LibTorch 1.13 and 2.x (see device.hpp).
#include "treemesh/nn/device.hpp"

#include <algorithm>
#include <chrono>
#include <cstdlib>
#include <thread>

#include <ATen/autocast_mode.h>
#include <torch/cuda.h>
#include <torch/torch.h>
#include <torch/version.h>

#include <fmt/format.h>

#include "treemesh/error.hpp"

// LibTorch 2.4 gave autocast a device-type argument (the per-device functions are deprecated
// there and later removed).
#if TORCH_VERSION_MAJOR > 2 || (TORCH_VERSION_MAJOR == 2 && TORCH_VERSION_MINOR >= 4)
#define TREEMESH_AUTOCAST_BY_DEVICE_TYPE 1
#endif

namespace treemesh {

bool cuda_available() { return torch::cuda::is_available(); }

torch::Device parse_device(const std::string& name) {
  torch::Device d(torch::kCPU);
  try {
    d = torch::Device(name);
  } catch (const std::exception&) {
    fail("--device {}: expected cpu or cuda[:N]", name);
  }
  if (!d.is_cpu() && !d.is_cuda()) fail("--device {}: only cpu and cuda are supported", name);
  if (d.is_cuda()) {
    if (!cuda_available())
      fail("--device {}: this LibTorch has no usable CUDA device (a CPU build, or no GPU / driver here)", name);
    const int64_t n = int64_t(torch::cuda::device_count());
    if (d.has_index() && d.index() >= n) fail("--device {}: this machine has {} CUDA device(s)", name, n);
    if (!d.has_index()) d = torch::Device(torch::kCUDA, 0);
  }
  return d;
}

void init_torch_threads(int threads) {
  int n = threads;
  if (n <= 0) {
    const char* env = std::getenv("TREEMESH_THREADS");
    n = env && *env ? std::atoi(env) : int(std::thread::hardware_concurrency());
  }
  at::set_num_threads(std::max(1, n));
}

std::string describe_device(const torch::Device& d) {
  if (d.is_cpu()) return "cpu";
  return d.str();
}

void synchronize(const torch::Device& d) {
  if (d.is_cuda()) torch::cuda::synchronize(d.index());
}

double measure_gemm_rate(int64_t m, int64_t k, int64_t n, torch::ScalarType dtype, const torch::Device& device,
                         double seconds) {
  using Clock = std::chrono::steady_clock;
  torch::NoGradGuard ng;
  auto o = torch::TensorOptions().dtype(dtype).device(device);
  auto a = torch::randn({m, k}, o), b = torch::randn({k, n}, o);
  torch::mm(a, b);  // first-call costs (packing buffers, kernel selection)
  synchronize(device);
  double best = 0, total = 0;
  while (total < seconds) {
    const auto t0 = Clock::now();
    auto c = torch::mm(a, b);
    synchronize(device);
    const double s = std::chrono::duration<double>(Clock::now() - t0).count();
    total += s;
    best = std::max(best, 2.0 * double(m) * double(k) * double(n) / std::max(s, 1e-9));
  }
  return best;
}

std::string resolve_precision(const std::string& precision, const torch::Device& device, std::string* why) {
  if (precision == "bf16" || precision == "fp32") {
    if (why) *why = "as asked";
    return precision;
  }
  if (precision != "auto") fail("precision {}: expected auto, bf16 or fp32", precision);
  if (device.is_cuda()) {
    if (why) *why = "auto: bf16 on CUDA";
    return "bf16";
  }
  // a decoder layer's feed-forward product at a training micro-batch's length
  static const std::pair<double, double> rates = [] {
    const torch::Device cpu(torch::kCPU);
    return std::pair{measure_gemm_rate(512, 512, 2048, torch::kBFloat16, cpu, 0.15),
                     measure_gemm_rate(512, 512, 2048, torch::kFloat, cpu, 0.15)};
  }();
  const bool bf16 = rates.first > 1.1 * rates.second;  // ties go to fp32: exact, and no casts
  if (why)
    *why = fmt::format("auto: bf16 GEMM {:.0f} GFLOP/s, fp32 {:.0f} GFLOP/s on this CPU", rates.first / 1e9,
                       rates.second / 1e9);
  return bf16 ? "bf16" : "fp32";
}

namespace {

void set_autocast(bool cuda, bool on, torch::ScalarType dtype) {
#ifdef TREEMESH_AUTOCAST_BY_DEVICE_TYPE
  const at::DeviceType type = cuda ? at::kCUDA : at::kCPU;
  at::autocast::set_autocast_enabled(type, on);
  at::autocast::set_autocast_dtype(type, dtype);
#else
  if (cuda) {
    at::autocast::set_enabled(on);
    at::autocast::set_autocast_gpu_dtype(dtype);
  } else {
    at::autocast::set_cpu_enabled(on);
    at::autocast::set_autocast_cpu_dtype(dtype);
  }
#endif
}

bool autocast_enabled(bool cuda) {
#ifdef TREEMESH_AUTOCAST_BY_DEVICE_TYPE
  return at::autocast::is_autocast_enabled(cuda ? at::kCUDA : at::kCPU);
#else
  return cuda ? at::autocast::is_enabled() : at::autocast::is_cpu_enabled();
#endif
}

torch::ScalarType autocast_dtype(bool cuda) {
#ifdef TREEMESH_AUTOCAST_BY_DEVICE_TYPE
  return at::autocast::get_autocast_dtype(cuda ? at::kCUDA : at::kCPU);
#else
  return cuda ? at::autocast::get_autocast_gpu_dtype() : at::autocast::get_autocast_cpu_dtype();
#endif
}

}  // namespace

AutocastScope::AutocastScope(bool on, const torch::Device& device, torch::ScalarType dtype)
    : on_(on), cuda_(device.is_cuda()) {
  if (!on_) return;
  if (dtype == torch::kHalf && !cuda_) fail("fp16 autocast is for CUDA only (use bf16 on the CPU)");
  was_enabled_ = autocast_enabled(cuda_);
  was_dtype_ = autocast_dtype(cuda_);
  set_autocast(cuda_, true, dtype);
  at::autocast::increment_nesting();
}

AutocastScope::~AutocastScope() {
  if (!on_) return;
  if (at::autocast::decrement_nesting() == 0) at::autocast::clear_cache();
  set_autocast(cuda_, was_enabled_, was_dtype_);  // an enclosing scope keeps its state
}

}  // namespace treemesh
