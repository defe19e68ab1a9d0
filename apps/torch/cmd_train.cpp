// treemesh train --data DATASET --preset small --out runs/NAME [--steps N] [--resume] [--config FILE]
#include <unistd.h>

#include <csignal>
#include <cstdlib>
#include <fstream>
#include <filesystem>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "command.hpp"
#include "treemesh/data/dataset.hpp"
#include "treemesh/error.hpp"
#include "treemesh/mesh/io.hpp"
#include "treemesh/model/model_config.hpp"
#include "treemesh/model/treemeshgpt.hpp"
#include "treemesh/train/distributed.hpp"
#include "treemesh/train/export_weights.hpp"
#include "treemesh/train/trainer.hpp"

namespace {

using namespace treemesh;
namespace fs = std::filesystem;

std::atomic<bool> g_interrupt{false};

// OpenMP threads that spin while waiting make LibTorch ~10x slower on a shared, busy CPU
// (measured: tiny preset 28 -> 474 tokens/s at load 8 on 2 cores). libgomp reads
// OMP_WAIT_POLICY when it is loaded, so the process re-executes itself once with
// OMP_WAIT_POLICY=PASSIVE unless the variable is already set. [O(1)]
void ensure_passive_openmp() {
  if (std::getenv("OMP_WAIT_POLICY")) return;
  std::ifstream f("/proc/self/cmdline", std::ios::binary);
  std::string all((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
  std::vector<std::string> args;
  for (size_t i = 0; i < all.size();) {
    size_t j = all.find('\0', i);
    if (j == std::string::npos) j = all.size();
    args.push_back(all.substr(i, j - i));
    i = j + 1;
  }
  if (args.empty()) return;
  std::vector<char*> argv;
  for (auto& a : args) argv.push_back(a.data());
  argv.push_back(nullptr);
  ::setenv("OMP_WAIT_POLICY", "PASSIVE", 1);
  ::execv("/proc/self/exe", argv.data());  // returns only on failure: go on as we are
}
extern "C" void on_signal(int) { g_interrupt = true; }

struct TrainArgs {
  std::string data, preset, out, config, export_path, init_weights, dtype = "bf16";
  std::vector<std::string> files;
  int64_t steps = 0, batch = 0, accumulate = 0, max_faces = 0, max_samples = 0, checkpoint_every = 0,
          val_every = 0, val_samples = -1, warmup = -1;
  double lr = 0;
  int64_t seed = -1;
  int threads = 0;
  bool resume = false, no_bf16 = false, no_augment = false, quiet = false;
};

// Flags override the config file, which overrides the preset's defaults.
TrainConfig effective_config(const TrainArgs& a) {
  TrainConfig c;
  if (!a.config.empty()) c = train_config_from_json(read_file(a.config), a.config);
  if (!a.preset.empty()) {
    c.preset = a.preset;
    c.model = model_preset(a.preset);
  }
  if (!a.data.empty()) c.data = a.data, c.files.clear();
  if (!a.files.empty()) c.files = a.files, c.data.clear();
  if (!a.init_weights.empty()) c.init_weights = a.init_weights;
  if (a.steps) c.steps = a.steps;
  if (a.batch) c.batch = a.batch;
  if (a.accumulate) c.accumulate = a.accumulate;
  if (a.max_faces) c.max_faces = a.max_faces;
  if (a.max_samples) c.max_samples = a.max_samples;
  if (a.checkpoint_every) c.checkpoint_every = a.checkpoint_every;
  if (a.val_every) c.val_every = a.val_every;
  if (a.val_samples >= 0) c.val_samples = a.val_samples;
  if (a.warmup >= 0) c.warmup = a.warmup;
  if (a.lr > 0) c.lr = a.lr, c.min_lr = std::min(c.min_lr, a.lr);
  if (a.seed >= 0) c.seed = uint64_t(a.seed);
  if (a.threads) c.threads = a.threads;
  if (a.no_bf16) c.bf16 = false;
  if (a.no_augment) c.augment = false;
  if (a.quiet) c.progress = false;
  return c;
}

// The training and validation items of the config's data.
struct LoadedData {
  std::unique_ptr<Dataset> dataset;
  std::unique_ptr<MeshSource> source;
  TrainData data;
};

LoadedData load_data(const TrainConfig& c, bool lead) {
  LoadedData L;
  if (!c.files.empty()) {
    // Mesh files: every file trains; validation is the same files un-augmented.
    L.source = make_file_source(c.files);
    for (int64_t i = 0; i < L.source->size(); ++i) L.data.train_items.push_back(i);
    L.data.val_items = L.data.train_items;
  } else {
    L.dataset = std::make_unique<Dataset>(Dataset::open(c.data));
    if (L.dataset->bits() != c.model.quant_bits)
      fail("{}: dataset has {}-bit meshes, the model is {}-bit", c.data, L.dataset->bits(), c.model.quant_bits);
    L.source = make_dataset_source(*L.dataset);
    int64_t skipped = 0;
    for (int64_t i : L.dataset->split(c.train_split)) {
      const auto& s = L.dataset->sample(i);
      if (s.faces > c.max_faces || s.faces < c.min_faces) {
        ++skipped;
        continue;
      }
      L.data.train_items.push_back(i);
      if (c.max_samples > 0 && int64_t(L.data.train_items.size()) >= c.max_samples) break;
    }
    for (int64_t i : L.dataset->split(c.val_split))
      if (L.dataset->sample(i).faces <= c.max_faces) L.data.val_items.push_back(i);
    if (lead)
      fmt::print(stderr, "train: {} training samples ({} over {} faces skipped), {} validation samples\n",
                 L.data.train_items.size(), skipped, c.max_faces, L.data.val_items.size());
    if (L.data.train_items.empty()) fail("{}: split '{}' has no samples within the face limits", c.data, c.train_split);
  }
  L.data.train = L.source.get();
  L.data.val = L.data.val_items.empty() ? nullptr : L.source.get();
  return L;
}

const bool train_registered = cli::add_command(
    "train", "Train a TreeMeshGPT model from a dataset (resumable; data-parallel via RANK/WORLD_SIZE)",
    [](CLI::App& sub) {
      auto a = std::make_shared<TrainArgs>();
      sub.add_option("--data", a->data, "dataset folder (treemesh dataset build)");
      sub.add_option("--files", a->files, "train on these mesh files instead of a dataset");
      sub.add_option("--preset", a->preset, "model preset: tiny, small, paper-7bit, paper-9bit");
      sub.add_option("--out", a->out, "run folder (config, log, plot, checkpoints)")->required();
      sub.add_option("--config", a->config, "JSON train config (flags override it; see docs/train.md)");
      sub.add_option("--steps", a->steps, "optimizer steps in total (raise it with --resume to train longer)");
      sub.add_option("--batch", a->batch, "samples per micro-batch per process");
      sub.add_option("--accumulate", a->accumulate, "micro-batches per optimizer step");
      sub.add_option("--lr", a->lr, "peak learning rate");
      sub.add_option("--warmup", a->warmup, "linear warm-up steps");
      sub.add_option("--max-faces", a->max_faces, "skip samples with more faces");
      sub.add_option("--max-samples", a->max_samples, "use only the first N training samples");
      sub.add_option("--checkpoint-every", a->checkpoint_every, "steps between checkpoints");
      sub.add_option("--val-every", a->val_every, "steps between validation passes");
      sub.add_option("--val-samples", a->val_samples, "validation samples per pass");
      sub.add_option("--init-weights", a->init_weights,
                     "start a new run from these weights (.tmw or .pt; same model config)");
      sub.add_option("--seed", a->seed, "random seed (init, data order, augmentation)");
      sub.add_option("--threads", a->threads, "LibTorch threads");
      sub.add_flag("--resume", a->resume, "continue the run in --out from its latest checkpoint");
      sub.add_flag("--no-bf16", a->no_bf16, "fp32 forward instead of bf16 autocast");
      sub.add_flag("--no-augment", a->no_augment, "no augmentation (memorization)");
      sub.add_flag("-q,--quiet", a->quiet, "no progress line");
      sub.add_option("--export", a->export_path,
                     "write the run's latest checkpoint as a .tmw weights file for `generate` and exit");
      sub.add_option("--dtype", a->dtype, "--export precision: bf16 (half the size) or fp32");
      return [a] {
        if (!a->export_path.empty()) {
          const TrainConfig cfg = read_run_config(a->out);
          int64_t step = 0;
          const std::string ck = latest_checkpoint(a->out, &step);
          if (ck.empty()) fail("{}: no checkpoint to export", a->out);
          TreeMeshGPT model = load_checkpoint_model(ck, cfg.model);
          nlohmann::json extra;
          extra["trained_by"] = "treemesh train";
          extra["step"] = step;
          extra["preset"] = cfg.preset;
          export_weights(*model, a->export_path, a->dtype, extra.dump());
          fmt::print(stderr, "train: exported {} (step {}) -> {}\n", ck, step, a->export_path);
          return 0;
        }
        ensure_passive_openmp();
        const DistributedEnv env = distributed_env_from_environment();
        TrainConfig cfg;
        if (a->resume && fs::exists(fs::path(a->out) / "config.json")) {
          cfg = read_run_config(a->out);
          if (a->steps) cfg.steps = a->steps;  // training longer is the one change a resume takes
          if (a->quiet) cfg.progress = false;
        } else {
          cfg = effective_config(*a);
        }
        validate(cfg);
        std::unique_ptr<ProcessGroup> group;
        if (env.world > 1) group = ProcessGroup::connect(env);
        const bool lead = env.rank == 0;
        LoadedData data = load_data(cfg, lead);
        std::signal(SIGINT, on_signal);
        std::signal(SIGTERM, on_signal);
        TrainHooks hooks;
        hooks.interrupt = &g_interrupt;
        TrainResult r = train_model(cfg, data.data, a->out, a->resume, group.get(), hooks);
        if (lead) {
          const auto& last = r.steps.empty() ? StepRecord{} : r.steps.back();
          fmt::print(stderr, "train: {} at step {}/{}{}; checkpoint {}\n",
                     r.finished ? "finished" : r.converged ? "converged" : "stopped", r.step,
                     cfg.steps, r.steps.empty() ? "" : fmt::format(", last loss {:.4f}", last.loss), r.checkpoint);
        }
        return 0;
      };
    });

}  // namespace
