// c10d process group (Gloo) for data-parallel training.
#include "treemesh/train/distributed.hpp"

#include <cstdlib>
#include <string>

#include "treemesh/error.hpp"

#if __has_include(<gloo/algorithm.h>)
#define TREEMESH_HAVE_GLOO 1
#ifndef USE_C10D_GLOO
#define USE_C10D_GLOO 1
#endif
#include <torch/csrc/distributed/c10d/ProcessGroupGloo.hpp>
#include <torch/csrc/distributed/c10d/TCPStore.hpp>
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
  e.world = env_int("WORLD_SIZE", 1, 1, 65536);
  e.rank = env_int("RANK", 0, 0, 65535);
  if (e.rank >= e.world) fail("environment: RANK={} must be < WORLD_SIZE={}", e.rank, e.world);
  if (const char* a = std::getenv("MASTER_ADDR"); a && *a) e.master_addr = a;
  e.master_port = env_int("MASTER_PORT", 29500, 1, 65535);
  e.timeout_seconds = env_int("TREEMESH_DIST_TIMEOUT", 1800, 1, 86400 * 7);
  return e;
}

#ifdef TREEMESH_HAVE_GLOO

namespace {

class GlooGroup final : public ProcessGroup {
 public:
  explicit GlooGroup(const DistributedEnv& env) : rank_(env.rank), world_(env.world) {
    try {
      c10d::TCPStoreOptions so;
      so.port = uint16_t(env.master_port);
      so.isServer = env.rank == 0;
      so.numWorkers = size_t(env.world);
      so.waitWorkers = true;
      so.timeout = std::chrono::seconds(env.timeout_seconds);
      store_ = c10::make_intrusive<c10d::TCPStore>(env.master_addr, so);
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
  void all_reduce_sum(std::vector<torch::Tensor>& t) override {
    run([&] { pg_->allreduce(t)->wait(); });
  }
  void broadcast(std::vector<torch::Tensor>& t) override {
    // one tensor per call: Gloo's broadcast takes a single tensor per rank
    for (auto& x : t) {
      std::vector<torch::Tensor> one{x};
      run([&] { pg_->broadcast(one)->wait(); });
    }
  }
  void barrier() override {
    run([&] { pg_->barrier()->wait(); });
  }

 private:
  static std::string first_line(const std::string& s) { return s.substr(0, s.find('\n')); }
  template <class F>
  void run(F&& f) {
    try {
      f();
    } catch (const std::exception& e) {
      fail("distributed: rank {}: collective failed: {}", rank_, first_line(e.what()));
    }
  }
  int rank_, world_;
  c10::intrusive_ptr<c10d::Store> store_;
  c10::intrusive_ptr<c10d::ProcessGroupGloo> pg_;
};

}  // namespace

bool distributed_available() { return true; }

std::unique_ptr<ProcessGroup> ProcessGroup::connect(const DistributedEnv& env) {
  return std::make_unique<GlooGroup>(env);
}

#else

bool distributed_available() { return false; }

std::unique_ptr<ProcessGroup> ProcessGroup::connect(const DistributedEnv& env) {
  fail("distributed: this build has no Gloo (install libgloo-dev and rebuild) - WORLD_SIZE={} needs it",
       env.world);
}

#endif

}  // namespace treemesh
