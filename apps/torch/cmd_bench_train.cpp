// treemesh bench train --data DATASET: the trainer's speed on real samples. Runs `treemesh
// train`'s own loop (train_model) for a few steps per variant on the same samples, and reports
// tokens/s, achieved GFLOP/s (matrix products of the model, forward + backward = 3x forward)
// against the GEMM peak of its precision measured in the same run, and where the step time
// goes; bf16 autocast and fp32 side by side (the faster is what `train --precision auto` picks).
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <map>

#include <nlohmann/json.hpp>

#include "command.hpp"
#include "full_commands.hpp"
#include "model_cli_util.hpp"
#include "treemesh/data/dataset.hpp"
#include "treemesh/error.hpp"
#include "treemesh/nn/device.hpp"
#include "treemesh/model/model_config.hpp"
#include "treemesh/nn/treemeshgpt.hpp"
#include "treemesh/train/sample_loader.hpp"
#include "treemesh/train/trainer.hpp"

namespace treemesh::cli {
namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

struct BenchTrainArgs {
  std::string data, preset = "small", attention = "split", device = "cpu", precision = "both";
  int64_t batch = 1, accumulate = 4, steps = 8, warmup = 2, max_faces = 500, bucket_steps = 8;
  bool no_bucket = false, baseline = false, json = false;
  int threads = 0;  // 0: $TREEMESH_THREADS, else every core
  uint64_t seed = 0;
};

// The best GEMM rate in `dtype` of a few products at the decoder's shapes and a square one
// (FLOP/s). The trainer's matmuls in that precision cannot beat this on the same machine.
// On a GPU, a large square product is added (a GPU's peak needs big tiles). [O(seconds)]
double measure_gemm_peak(int threads, const torch::Device& device, torch::ScalarType dtype) {
  at::set_num_threads(threads);
  double best = 0;
  std::vector<std::array<int64_t, 3>> shapes = {{1024, 1024, 1024}, {1024, 256, 2048}, {1024, 1024, 256}};
  if (device.is_cuda()) shapes.push_back({8192, 8192, 8192});
  for (auto [m, k, n] : shapes) best = std::max(best, measure_gemm_rate(m, k, n, dtype, device, 0.3));
  return best;
}

struct Variant {
  std::string name;
  TrainConfig cfg;
};

struct Measured {
  std::string name, precision;
  int64_t steps = 0, tokens = 0, padded = 0, samples = 0;
  double seconds = 0, flops = 0;
  double batch = 0, encoder = 0, embed = 0, decoder = 0, heads = 0, backward = 0, optimizer = 0, wait = 0;
};

// Runs cfg.steps steps of the trainer in a scratch folder; the first `warmup` steps are not
// counted. The loader is deterministic, so every variant trains on the same samples (with
// bucketing across steps, grouped differently). [O(steps)]
Measured run_variant(const Variant& v, const TrainData& data, int64_t warmup) {
  const fs::path dir = fs::temp_directory_path() / fmt::format("treemesh-bench-train-{}", ::getpid());
  fs::remove_all(dir);
  Measured m;
  m.name = v.name;
  m.precision = v.cfg.precision;
  TrainHooks hooks;
  int64_t seen = 0;
  hooks.on_step = [&](const StepRecord& r) {
    if (++seen <= warmup) return;
    ++m.steps;
    m.tokens += r.tokens, m.padded += r.padded_tokens, m.seconds += r.seconds, m.flops += r.flops;
    m.batch += r.batch_s, m.encoder += r.encoder_s, m.embed += r.embed_s, m.decoder += r.decoder_s;
    m.heads += r.heads_s, m.backward += r.backward_s, m.optimizer += r.optimizer_s, m.wait += r.wait_seconds;
  };
  try {
    train_model(v.cfg, data, dir.string(), false, nullptr, hooks);
  } catch (...) {
    fs::remove_all(dir);
    throw;
  }
  fs::remove_all(dir);
  return m;
}

int run_bench_train(const BenchTrainArgs& a) {
  if (a.data.empty()) fail("bench train: --data DATASET is required (treemesh dataset build)");
  if (a.steps < 1 || a.warmup < 0) fail("bench train: need --steps >= 1 and --warmup >= 0");
  Dataset ds = Dataset::open(a.data);
  auto source = make_dataset_source(ds);
  TrainData data;
  for (int64_t i : ds.split("train"))
    if (ds.sample(i).faces <= a.max_faces) data.train_items.push_back(i);
  if (data.train_items.empty()) fail("{}: no training samples of at most {} faces", a.data, a.max_faces);
  data.train = source.get();

  TrainConfig base;
  base.data = a.data;
  base.preset = a.preset;
  base.model = model_preset(a.preset);
  if (base.model.quant_bits != ds.bits())
    fail("{}: dataset has {}-bit meshes, preset {} is {}-bit", a.data, ds.bits(), a.preset, base.model.quant_bits);
  base.batch = a.batch, base.accumulate = a.accumulate;
  base.steps = a.warmup + a.steps;
  base.warmup = 0, base.lr = 1e-4;
  base.max_faces = a.max_faces;
  base.checkpoint_every = base.val_every = 1 << 30;
  base.val_samples = 0;
  base.progress = false;
  init_torch_threads(a.threads);  // 0: $TREEMESH_THREADS, else every core
  base.threads = at::get_num_threads();
  base.device = a.device;
  const torch::Device device = parse_device(a.device);
  base.seed = a.seed;
  base.attention = a.attention;
  base.bucket = !a.no_bucket;
  base.bucket_steps = a.bucket_steps;
  validate(base);

  // the precisions to run: both (bf16 autocast and fp32, each measured), or one; auto is
  // what `train` picks here
  std::vector<std::string> precisions = {"bf16", "fp32"};
  std::string auto_why;
  const std::string auto_pick = resolve_precision("auto", device, &auto_why);
  if (a.precision != "both") precisions = {a.precision == "auto" ? auto_pick : a.precision};
  std::vector<Variant> variants;
  if (a.baseline) {
    // the trainer as the bundled model was trained: attention over the full masked square,
    // no bucketing, one sample per micro-batch (padded batches were slower than accumulation)
    Variant b{fmt::format("baseline (full, batch 1 x {})", a.batch * a.accumulate), base};
    b.cfg.attention = "full", b.cfg.bucket = false;
    b.cfg.batch = 1, b.cfg.accumulate = a.batch * a.accumulate;
    b.cfg.precision = precisions[0];
    variants.push_back(b);
  }
  for (const std::string& p : precisions) {
    Variant v{fmt::format("{}, {}, batch {} x {}, bucket {}", p, a.attention, a.batch, a.accumulate,
                          a.no_bucket ? "off" : fmt::format("{} steps", a.bucket_steps)),
              base};
    v.cfg.precision = p;
    variants.push_back(v);
  }

  init_torch_threads(a.threads);
  const int threads = at::get_num_threads();
  nlohmann::ordered_json out;
  out["preset"] = a.preset;
  out["model"] = describe(base.model);
  out["batch"] = a.batch;
  out["accumulate"] = a.accumulate;
  out["steps"] = a.steps;
  out["device"] = describe_device(device);
  std::fprintf(stderr, "bench train: on %s: ", describe_device(device).c_str());
  std::fprintf(stderr, "%s, %lld samples per step (batch %lld x %lld), %lld + %lld steps per variant\n",
               describe(base.model).c_str(), (long long)(a.batch * a.accumulate), (long long)a.batch,
               (long long)a.accumulate, (long long)a.warmup, (long long)a.steps);
  // each precision's GEMM peak, the best seen before and after the runs
  auto dtype_of = [](const std::string& p) { return p == "bf16" ? torch::kBFloat16 : torch::kFloat; };
  std::map<std::string, double> peak;
  for (const std::string& p : precisions) peak[p] = measure_gemm_peak(threads, device, dtype_of(p));  // every variant's
  std::vector<Measured> results;
  for (auto& v : variants) {
    std::fprintf(stderr, "bench train: running %s ...\n", v.name.c_str());
    results.push_back(run_variant(v, data, a.warmup));
    double& pk = peak[v.cfg.precision];
    pk = std::max(pk, measure_gemm_peak(threads, device, dtype_of(v.cfg.precision)));
  }
  out["gemm_peak_gflops"] = peak.count("bf16") ? peak["bf16"] / 1e9 : peak.begin()->second / 1e9;
  out["precision_auto"] = auto_pick;
  out["precision_auto_reason"] = auto_why;
  for (auto& [p, pk] : peak) {
    out["gemm_peak_gflops_" + p] = pk / 1e9;
    if (device.is_cuda())
      std::printf("%s GEMM peak (measured on %s, best seen): %.0f GFLOP/s\n", p.c_str(), describe_device(device).c_str(),
                  pk / 1e9);
    else
      std::printf("%s GEMM peak (measured, %d threads, best seen): %.0f GFLOP/s\n", p.c_str(), threads, pk / 1e9);
  }
  std::printf("train --precision auto here: %s (%s)\n", auto_pick.c_str(), auto_why.c_str());
  std::printf("%-42s %9s %9s %8s %8s %6s | %s\n", "variant", "tokens/s", "s/step", "GFLOP/s", "of peak", "pad%",
              "batch enc embed dec heads bwd opt wait (% of step)");
  nlohmann::ordered_json rows = nlohmann::ordered_json::array();
  for (auto& m : results) {
    const double tps = double(m.tokens) / m.seconds, gf = m.flops / m.seconds / 1e9;
    const double pk = peak[m.precision];
    auto pct = [&](double s) { return 100.0 * s / m.seconds; };
    std::printf("%-42s %9.0f %9.3f %8.1f %7.1f%% %5.1f%% | %.0f %.0f %.0f %.0f %.0f %.0f %.0f %.0f\n", m.name.c_str(), tps,
                m.seconds / double(m.steps), gf, 100 * gf * 1e9 / pk,
                100.0 * double(m.padded - m.tokens) / double(std::max<int64_t>(1, m.padded)), pct(m.batch),
                pct(m.encoder), pct(m.embed), pct(m.decoder), pct(m.heads), pct(m.backward), pct(m.optimizer),
                pct(m.wait));
    nlohmann::ordered_json r;
    r["variant"] = m.name;
    r["tokens_per_s"] = tps;
    r["seconds_per_step"] = m.seconds / double(m.steps);
    r["model_gflop_per_step"] = m.flops / double(m.steps) / 1e9;
    r["gflops"] = gf;
    r["precision"] = m.precision;
    r["fraction_of_peak"] = gf * 1e9 / pk;
    r["padding_fraction"] = double(m.padded - m.tokens) / double(std::max<int64_t>(1, m.padded));
    r["phases_s"] = {{"batch", m.batch},     {"encoder", m.encoder},   {"embed", m.embed},
                     {"decoder", m.decoder}, {"heads", m.heads},       {"backward", m.backward},
                     {"optimizer", m.optimizer}, {"loader_wait", m.wait}};
    rows.push_back(r);
  }
  if (results.size() == 2)
    std::printf("%s: %.2fx tokens/s\n", a.baseline ? "speed-up" : "fp32 / bf16", (double(results[1].tokens) / results[1].seconds) /
                                                  (double(results[0].tokens) / results[0].seconds));
  out["variants"] = rows;
  if (a.json) std::printf("%s\n", out.dump(2).c_str());
  return 0;
}

const bool registered = add_command(
    "bench train", std::string(full_command_help("bench train")),
    [](CLI::App& sub) {
      auto a = std::make_shared<BenchTrainArgs>();
      sub.add_option("--data", a->data, "dataset folder (treemesh dataset build)")->required();
      sub.add_option("--preset", a->preset, "model preset")->capture_default_str();
      sub.add_option("--batch", a->batch, "samples per micro-batch")->capture_default_str();
      sub.add_option("--accumulate", a->accumulate, "micro-batches per step")->capture_default_str();
      sub.add_option("--steps", a->steps, "measured steps per variant")->capture_default_str();
      sub.add_option("--warmup", a->warmup, "steps run first and not measured")->capture_default_str();
      sub.add_option("--max-faces", a->max_faces, "skip training samples with more faces")->capture_default_str();
      sub.add_option("--attention", a->attention, "split or full")->capture_default_str();
      sub.add_flag("--no-bucket", a->no_bucket, "no length bucketing");
      sub.add_option("--bucket-steps", a->bucket_steps, "steps whose samples are bucketed by length together")
          ->capture_default_str();
      sub.add_flag("--baseline", a->baseline,
                   "first run the previous trainer on the same samples per step (full attention, no bucketing, "
                   "batch 1 x batch*accumulate)");
      add_threads_option(sub, a->threads);
      sub.add_option("--device", a->device, "cpu or cuda[:N]")->capture_default_str();
      sub.add_option("--seed", a->seed, "sample order and model seed")->capture_default_str();
      sub.add_option("--precision", a->precision,
                     "both (bf16 autocast and fp32, side by side), auto (what train picks here), bf16 or fp32")
          ->check(CLI::IsMember({"both", "auto", "bf16", "fp32"}))
          ->capture_default_str();
      sub.add_flag("--json", a->json, "print the results as JSON too");
      return [a] {
        return run_bench_train(*a);
      };
    });

}  // namespace
}  // namespace treemesh::cli
