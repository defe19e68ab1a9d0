#pragma once
// Background preparation of training samples. Global sample number k of a run maps to an
// item of the source by an epoch-wise permutation drawn from the run seed, and is prepared
// with its own seed (mix of run seed and k): the stream of samples depends only on
// (seed, k), so a resumed run or another rank sees exactly the samples it would have seen.
// Loader threads work ahead of the trainer (a window of `prefetch` samples).
#include <condition_variable>
#include <cstdint>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "treemesh/data/training_sample.hpp"

namespace treemesh {

// Epoch-wise shuffled order over `n` items. [O(n) per epoch, cached]
class SampleOrder {
 public:
  SampleOrder(int64_t n, uint64_t seed) : n_(n), seed_(seed) {}
  int64_t item(int64_t k);  // position in [0, n) of global sample k (not thread-safe)
  int64_t size() const { return n_; }

 private:
  int64_t n_;
  uint64_t seed_;
  int64_t epoch_ = -1;
  std::vector<int64_t> perm_;
};

class SampleLoader {
 public:
  // items: source indices this loader draws from (e.g. the train split, filtered).
  // A loader of rank r in a world of W processes taking `per_rank` samples from each
  // group of W * per_rank serves local sample s as global sample
  // (s / per_rank) * W * per_rank + r * per_rank + s % per_rank; the defaults serve k as k.
  SampleLoader(const MeshSource& source, std::vector<int64_t> items, SampleOptions options,
               uint64_t seed, int threads, int prefetch, int rank = 0, int world = 1,
               int64_t per_rank = 1);
  int64_t global_sample(int64_t local) const {
    return (local / per_rank_) * world_ * per_rank_ + rank_ * per_rank_ + local % per_rank_;
  }
  ~SampleLoader();
  SampleLoader(const SampleLoader&) = delete;
  SampleLoader& operator=(const SampleLoader&) = delete;

  // Local sample numbers below. Moves the window so that samples from k on are prepared (drops any earlier ones).
  void start_at(int64_t k);
  // Sample k (blocks until ready). k must be >= the window start; samples are normally
  // requested in increasing order. Throws Error when no item near k's can be used.
  PreparedSample get(int64_t k);
  // Seconds get() spent waiting for loader threads so far (the model waited that long).
  double wait_seconds() const { return wait_seconds_; }
  int64_t items() const { return int64_t(items_.size()); }

  // Prepares global sample k in the calling thread (what the loader threads run).
  PreparedSample prepare(int64_t k, int64_t* used_item = nullptr);

 private:
  void worker();
  const MeshSource& source_;
  std::vector<int64_t> items_;
  SampleOptions options_;
  uint64_t seed_;
  int prefetch_, rank_, world_;
  int64_t per_rank_;
  std::mutex mu_, order_mu_;
  std::condition_variable cv_;
  SampleOrder order_;
  int64_t base_ = 0, next_claim_ = 0;
  std::map<int64_t, PreparedSample> ready_;
  std::map<int64_t, std::string> errors_;
  bool stop_ = false;
  double wait_seconds_ = 0;
  std::vector<std::thread> threads_;
};

}  // namespace treemesh
