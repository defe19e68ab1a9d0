// c10d process groups for data-parallel training: Gloo (CPU, and GPU tensors through host
// copies) here, NCCL in distributed_nccl.cpp (builds with TREEMESH_WITH_NCCL).
#include "treemesh/train/distributed.hpp"

#include <cstdlib>
#include <string>

#include "treemesh/error.hpp"
#include "treemesh/nn/device.hpp"

#if __has_include(<gloo/algorithm.h>)
#define TREEMESH_HAVE_GLOO 1
#ifndef USE_C10D_GLOO
#define USE_C10D_GLOO 1
#endif
#include <torch/csrc/distributed/c10d/ProcessGroupGloo.hpp>

#include "distributed_store.hpp"
#endif

namespace treemesh {

namespace {

int env_int(const char* name, int fallback, int lo, int hi) {
  const char* v = std::getenv(name);
  if (!v || !*v) return fallback;
  char* end = nullptr;
  const long x = std::strtol(v, &end, 10);
  if (*end != '\0' || x < lo || x > hi) fail("environment: {}='{}' is not an integer in {}..{}", name, v, lo, hi);
  return int(x);
}

}  // namespace

DistributedEnv distributed_env_from_environment() {
  DistributedEnv e;
  auto set = [](const char* name) {
    const char* v = std::getenv(name);
    return v && *v;
  };
  // torchrun's variables win; srun's stand in where they are absent. SLURM_STEP_NUM_TASKS is
  // set by srun only: a single process inside an sbatch/salloc allocation (SLURM_NTASKS and
  // SLURM_PROCID set, no step) is not taken for a rank of a group
  const bool slurm = !set("WORLD_SIZE") && !set("RANK") && set("SLURM_STEP_NUM_TASKS") && set("SLURM_PROCID");
  const char* world_var = slurm ? "SLURM_STEP_NUM_TASKS" : "WORLD_SIZE";
  const char* rank_var = slurm ? "SLURM_PROCID" : "RANK";
  e.world = env_int(world_var, 1, 1, 65536);
  e.rank = env_int(rank_var, 0, 0, 65535);
  if (e.rank >= e.world) fail("environment: {}={} must be < {}={}", rank_var, e.rank, world_var, e.world);
  e.local_rank = env_int(slurm ? "SLURM_LOCALID" : "LOCAL_RANK", e.rank, 0, 65535);
  if (const char* a = std::getenv("MASTER_ADDR"); a && *a) e.master_addr = a;
  e.master_port = env_int("MASTER_PORT", 29500, 1, 65535);
  e.timeout_seconds = env_int("TREEMESH_DIST_TIMEOUT", 1800, 1, 86400 * 7);
  return e;
}

torch::Device training_device(const std::string& device, const DistributedEnv& env) {
  if (device == "cuda" && env.world > 1) return parse_device(fmt::format("cuda:{}", env.local_rank));
  return parse_device(device);
}

#ifdef TREEMESH_HAVE_GLOO

namespace detail {

c10::intrusive_ptr<c10d::Store> connect_store(const DistributedEnv& env) {
  c10d::TCPStoreOptions so;
  so.port = uint16_t(env.master_port);
  so.isServer = env.rank == 0;
  so.numWorkers = size_t(env.world);
  so.waitWorkers = true;
  so.timeout = std::chrono::seconds(env.timeout_seconds);
  return c10::make_intrusive<c10d::TCPStore>(env.master_addr, so);
}

std::string first_line(const std::string& s) { return s.substr(0, s.find('\n')); }

}  // namespace detail

namespace {

class GlooGroup final : public ProcessGroup {
 public:
  explicit GlooGroup(const DistributedEnv& env) : rank_(env.rank), world_(env.world) {
    try {
      store_ = detail::connect_store(env);
      auto opt = c10d::ProcessGroupGloo::Options::create(std::chrono::seconds(env.timeout_seconds));
      if (const char* ifname = std::getenv("GLOO_SOCKET_IFNAME"); ifname && *ifname)
        opt->devices.push_back(c10d::ProcessGroupGloo::createDeviceForInterface(ifname));
      else if (env.master_addr == "127.0.0.1" || env.master_addr == "localhost")
        opt->devices.push_back(c10d::ProcessGroupGloo::createDeviceForHostname("127.0.0.1"));
      else
        opt->devices.push_back(c10d::ProcessGroupGloo::createDefaultDevice());
      opt->threads = 1;
      pg_ = c10::make_intrusive<c10d::ProcessGroupGloo>(store_, env.rank, env.world, opt);
    } catch (const std::exception& e) {
      fail("distributed: rank {} of {} cannot join {}:{}: {}", env.rank, env.world, env.master_addr,
           env.master_port, first_line(e.what()));
    }
  }
  int rank() const override { return rank_; }
  int world() const override { return world_; }
  // Tensors on a GPU travel through host copies: Gloo's CUDA collectives exist only in CUDA
  // builds of it, the copies work with every build (NCCL is the fast path for GPUs).
  void all_reduce_sum(std::vector<torch::Tensor>& t) override {
    std::vector<torch::Tensor> host = on_host(t);
    run([&] { pg_->allreduce(host)->wait(); });
    copy_back(host, t);
  }
  void broadcast(std::vector<torch::Tensor>& t) override {
    // one tensor per call: Gloo's broadcast takes a single tensor per rank
    for (auto& x : t) {
      std::vector<torch::Tensor> one = on_host({x});
      run([&] { pg_->broadcast(one)->wait(); });
      if (!x.is_cpu()) x.copy_(one[0]);
    }
  }
  void barrier() override {
    run([&] { pg_->barrier()->wait(); });
  }

 private:
  static std::string first_line(const std::string& s) { return detail::first_line(s); }
  static std::vector<torch::Tensor> on_host(const std::vector<torch::Tensor>& t) {
    std::vector<torch::Tensor> h;
    for (auto& x : t) h.push_back(x.is_cpu() ? x : x.to(torch::kCPU));
    return h;
  }
  static void copy_back(const std::vector<torch::Tensor>& host, std::vector<torch::Tensor>& t) {
    for (size_t i = 0; i < t.size(); ++i)
      if (!t[i].is_cpu()) t[i].copy_(host[i]);
  }
  template <class F>
  void run(F&& f) {
    detail::run_collective(rank_, "", f);
  }
  int rank_, world_;
  c10::intrusive_ptr<c10d::Store> store_;
  c10::intrusive_ptr<c10d::ProcessGroupGloo> pg_;
};

}  // namespace

bool distributed_available() { return true; }

std::unique_ptr<ProcessGroup> ProcessGroup::connect(const DistributedEnv& env, const torch::Device& device) {
  const char* b = std::getenv("TREEMESH_DIST_BACKEND");
  const std::string backend = b && *b ? b : (device.is_cuda() && detail::nccl_built_in() ? "nccl" : "gloo");
  if (backend == "nccl") {
    if (!device.is_cuda()) fail("distributed: TREEMESH_DIST_BACKEND=nccl needs --device cuda");
    return detail::connect_nccl(env, device);
  }
  if (backend != "gloo") fail("environment: TREEMESH_DIST_BACKEND='{}': expected gloo or nccl", backend);
  return std::make_unique<GlooGroup>(env);
}

#else

bool distributed_available() { return false; }

std::unique_ptr<ProcessGroup> ProcessGroup::connect(const DistributedEnv& env, const torch::Device&) {
  fail("distributed: this build has no Gloo (install libgloo-dev and rebuild) - WORLD_SIZE={} needs it",
       env.world);
}

#endif

}  // namespace treemesh
