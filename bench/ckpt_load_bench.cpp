// Load time and peak memory for a large checkpoint: every tensor read into its own freshly
// allocated buffer (what a model load does). Set TREEMESH_BENCH_CKPT to a .pt written by
//   /usr/bin/python3 scripts/make_checkpoint_fixtures.py --synthetic /tmp/ckpt_big.pt --depth 6
// The .tmw benchmark converts it first (to TREEMESH_BENCH_CKPT + ".tmw"). Counters:
// model_MB (bytes loaded), peak_rss_MB (process high-water mark, from getrusage): a load that
// held the file twice would show peak_rss_MB near 2 x model_MB.
#include <benchmark/benchmark.h>
#include <sys/resource.h>

#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <memory>
#include <vector>

#include "treemesh/ckpt/weights_file.hpp"
#include "treemesh/ckpt/weights_source.hpp"

namespace {

const char* bench_path() { return std::getenv("TREEMESH_BENCH_CKPT"); }

double peak_rss_mb() {
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  return u.ru_maxrss / 1024.0;
}

// range(0): 1 = verify checksums (the library default), 0 = skip them.
// range(1): 0 = read into fresh allocations (page faults included: first touch of new memory
// is slow on this VM), 1 = into buffers allocated and touched once beforehand, as when a
// model's parameters already exist (isolates the reader's own cost).
void load_all(benchmark::State& state, const std::string& path) {
  uint64_t bytes = 0;
  std::vector<std::unique_ptr<unsigned char[]>> kept;
  if (state.range(1)) {
    treemesh::WeightsSource src = treemesh::WeightsSource::open(path);
    for (const auto& t : src.tensors()) {
      kept.emplace_back(new unsigned char[t.bytes()]);
      std::memset(kept.back().get(), 0, t.bytes());
    }
  }
  for (auto _ : state) {
    treemesh::WeightsSource src = treemesh::WeightsSource::open(path);
    src.set_verify_checksums(state.range(0) != 0);
    std::vector<std::unique_ptr<unsigned char[]>> fresh;  // uninitialised: no extra touch
    bytes = 0;
    for (size_t i = 0; i < src.tensors().size(); ++i) {
      const auto& t = src.tensors()[i];
      unsigned char* dst;
      if (state.range(1)) {
        dst = kept[i].get();
      } else {
        fresh.emplace_back(new unsigned char[t.bytes()]);
        dst = fresh.back().get();
      }
      src.read(t, dst, t.bytes());
      bytes += t.bytes();
    }
    benchmark::DoNotOptimize(fresh.data());
    benchmark::DoNotOptimize(kept.data());
  }
  state.SetBytesProcessed(static_cast<int64_t>(bytes) * state.iterations());
  state.counters["model_MB"] = bytes / 1e6;
  state.counters["peak_rss_MB"] = peak_rss_mb();
}

void BM_LoadTorchCheckpoint(benchmark::State& state) {
  if (!bench_path()) return state.SkipWithError("set TREEMESH_BENCH_CKPT to a large .pt");
  load_all(state, bench_path());
}

void BM_LoadTmw(benchmark::State& state) {
  if (!bench_path()) return state.SkipWithError("set TREEMESH_BENCH_CKPT to a large .pt");
  const std::string tmw = std::string(bench_path()) + ".tmw";
  if (!std::filesystem::exists(tmw)) {
    treemesh::WeightsSource src = treemesh::WeightsSource::open(bench_path());
    std::vector<treemesh::WeightsTensor> table;
    for (const auto& t : src.tensors()) table.push_back({t.name, t.dtype, t.shape});
    treemesh::WeightsWriter w(tmw, {}, table);
    for (const auto& t : src.tensors()) {
      std::vector<unsigned char> buf(t.bytes());
      src.read(t, buf.data(), buf.size());
      w.write_next(buf.data(), buf.size());
    }
    w.finish();
  }
  load_all(state, tmw);
}

}  // namespace

BENCHMARK(BM_LoadTorchCheckpoint)->Unit(benchmark::kMillisecond)->Iterations(3)
    ->ArgNames({"crc", "prefaulted"})->ArgsProduct({{1, 0}, {0, 1}});
BENCHMARK(BM_LoadTmw)->Unit(benchmark::kMillisecond)->Iterations(3)
    ->ArgNames({"crc", "prefaulted"})->ArgsProduct({{1, 0}, {0, 1}});
BENCHMARK_MAIN();
