// treemesh train --data DATASET --preset small --out runs/NAME [--steps N] [--resume] [--config FILE]
#include <unistd.h>

#include <csignal>
#include <cstdlib>
#include <fstream>
#include <functional>
#include <filesystem>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "command.hpp"
#include "full_commands.hpp"
#include "model_cli_util.hpp"
#include "treemesh/data/dataset.hpp"
#include "treemesh/data/synth.hpp"
#include "treemesh/error.hpp"
#include "treemesh/mesh/io.hpp"
#include "treemesh/model/model_config.hpp"
#include "treemesh/nn/treemeshgpt.hpp"
#include "treemesh/train/distributed.hpp"
#include "treemesh/train/export_weights.hpp"
#include "treemesh/train/trainer.hpp"

namespace {

using namespace treemesh;
namespace fs = std::filesystem;

std::atomic<bool> g_interrupt{false};
std::atomic<int> g_signal{0};

extern "C" void on_signal(int sig) {
  g_signal = sig;
  g_interrupt = true;
}

// Flags that each override one TrainConfig field. A flag is declared here once, with the field
// it sets, and only a flag given on the command line changes the config; the others keep the
// config file's (or the preset's) value.
class ConfigFlags {
 public:
  template <typename T>
  CLI::Option* add(CLI::App& sub, const std::string& flag, T TrainConfig::*field, const std::string& help) {
    auto value = std::make_shared<T>();
    CLI::Option* o = sub.add_option(flag, *value, help);
    setters_.push_back([o, value, field](TrainConfig& c) {
      if (o->count()) c.*field = *value;
    });
    return o;
  }
  // A flag that sets `field` to false when given (--no-bf16, --quiet).
  CLI::Option* add_off(CLI::App& sub, const std::string& flag, bool TrainConfig::*field, const std::string& help) {
    CLI::Option* o = sub.add_flag(flag, help);
    setters_.push_back([o, field](TrainConfig& c) {
      if (o->count()) c.*field = false;
    });
    return o;
  }
  // A flag that sets a string `field` to `value` when given (--no-bf16: precision fp32).
  CLI::Option* add_set(CLI::App& sub, const std::string& flag, std::string TrainConfig::*field, std::string value,
                       const std::string& help) {
    CLI::Option* o = sub.add_flag(flag, help);
    setters_.push_back([o, field, value](TrainConfig& c) {
      if (o->count()) c.*field = value;
    });
    return o;
  }
  // Applies the flags that were given, in declaration order. [O(flags)]
  void apply(TrainConfig& c) const {
    for (auto& set : setters_) set(c);
  }

 private:
  std::vector<std::function<void(TrainConfig&)>> setters_;
};

struct TrainArgs {
  std::string data, synth, preset, out, config, export_path, dtype = "bf16";
  std::vector<std::string> files;
  bool resume = false;
  ConfigFlags run_flags;       // also applied when resuming: training longer, quiet
  ConfigFlags new_run_flags;   // only for a new run (a resume keeps its saved config)
  CLI::Option* lr = nullptr;
};

// Flags override the config file, which overrides the preset's defaults.
TrainConfig effective_config(const TrainArgs& a) {
  TrainConfig c;
  if (!a.config.empty()) c = train_config_from_json(read_file(a.config), a.config);
  if (!a.preset.empty()) {
    c.preset = a.preset;
    c.model = model_preset(a.preset);
  }
  // Paths are stored absolute in the run's config, so `--resume` works from any folder.
  if (!a.data.empty()) c.data = fs::absolute(a.data).lexically_normal().string(), c.files.clear();
  if (!a.files.empty()) {
    c.files.clear();
    for (const std::string& f : a.files) c.files.push_back(fs::absolute(f).lexically_normal().string());
    c.data.clear();
  }
  if (!a.synth.empty()) c.synth = a.synth;
  a.new_run_flags.apply(c);
  a.run_flags.apply(c);
  if (a.lr->count()) c.min_lr = std::min(c.min_lr, c.lr);  // the schedule never rises at the end
  return c;
}

// The training and validation items of the config's data.
struct LoadedData {
  std::unique_ptr<Dataset> dataset;
  std::unique_ptr<MeshSource> source, synth, synth_val, mixed;
  TrainData data;
};

// Procedural meshes (TrainConfig::synth): alone, the synthetic items train and held-out
// seeds validate; mixed with a dataset or files, synthetic items make up synth_weight of the
// training items and validation stays on the other data.
std::string count_families(size_t n) { return fmt::format("{} {}", n, n == 1 ? "family" : "families"); }

void add_synth(const TrainConfig& c, LoadedData& L, bool lead) {
  const std::vector<SynthFamily> families = parse_synth_families(c.synth);
  if (!L.source) {
    L.synth = make_synth_source(families, 0, c.synth_items);
    for (int64_t i = 0; i < L.synth->size(); ++i) L.data.train_items.push_back(i);
    L.synth_val = make_synth_source(families, kSynthHeldOutSeed, std::max<int64_t>(1, c.val_samples));
    L.data.train = L.synth.get();
    L.data.val = L.synth_val.get();
    L.data.val_items.clear();
    for (int64_t i = 0; i < L.synth_val->size(); ++i) L.data.val_items.push_back(i);
    if (lead)
      fmt::print(stderr, "train: {} synthetic training meshes ({}, seeds from 0), {} held-out validation meshes\n",
                 L.data.train_items.size(), count_families(families.size()), L.data.val_items.size());
    return;
  }
  const int64_t base = int64_t(L.data.train_items.size());
  const int64_t n = std::min<int64_t>(c.synth_items, std::max<int64_t>(1, std::llround(base * c.synth_weight / (1 - c.synth_weight))));
  L.synth = make_synth_source(families, 0, n);
  L.mixed = make_concat_source(*L.source, *L.synth);
  for (int64_t i = 0; i < n; ++i) L.data.train_items.push_back(L.source->size() + i);
  L.data.train = L.mixed.get();
  L.data.val = L.data.val_items.empty() ? nullptr : L.mixed.get();
  if (lead)
    fmt::print(stderr, "train: + {} synthetic training meshes ({}): {:.0f}% of each epoch\n", n,
               count_families(families.size()), 100.0 * double(n) / double(base + n));
}

LoadedData load_data(const TrainConfig& c, bool lead) {
  LoadedData L;
  if (!c.files.empty()) {
    // Mesh files: every file trains; validation is the same files un-augmented.
    L.source = make_file_source(c.files);
    for (int64_t i = 0; i < L.source->size(); ++i) L.data.train_items.push_back(i);
    L.data.val_items = L.data.train_items;
  } else if (!c.data.empty()) {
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
  if (L.source) {
    L.data.train = L.source.get();
    L.data.val = L.data.val_items.empty() ? nullptr : L.source.get();
  }
  if (!c.synth.empty()) add_synth(c, L, lead);
  return L;
}

const bool train_registered = cli::add_command(
    "train", std::string(cli::full_command_help("train")),
    [](CLI::App& sub) {
      auto a = std::make_shared<TrainArgs>();
      ConfigFlags& run = a->run_flags;
      ConfigFlags& fresh = a->new_run_flags;
      sub.add_option("--data", a->data, "dataset folder (treemesh dataset build)");
      sub.add_option("--files", a->files, "train on these mesh files instead of a dataset");
      sub.add_option("--synth", a->synth,
                     "procedural meshes (treemesh dataset synth): 'all' or families; alone, or mixed with --data/--files");
      fresh.add(sub, "--synth-weight", &TrainConfig::synth_weight,
                "with --synth and --data/--files: the share of synthetic items per epoch");
      sub.add_option("--preset", a->preset, "model preset: tiny, small, paper-7bit, paper-9bit");
      sub.add_option("--out", a->out, "run folder (config, log, plot, checkpoints)")->required();
      sub.add_option("--config", a->config, "JSON train config (flags override it; see docs/train.md)");
      run.add(sub, "--steps", &TrainConfig::steps, "optimizer steps in total (raise it with --resume to train longer)");
      fresh.add(sub, "--batch", &TrainConfig::batch, "samples per micro-batch per process");
      fresh.add(sub, "--accumulate", &TrainConfig::accumulate, "micro-batches per optimizer step");
      fresh.add(sub, "--bucket-steps", &TrainConfig::bucket_steps,
                "with --batch > 1: sort the samples of this many steps by length together (less padding)");
      a->lr = fresh.add(sub, "--lr", &TrainConfig::lr, "peak learning rate");
      fresh.add(sub, "--warmup", &TrainConfig::warmup, "linear warm-up steps");
      fresh.add(sub, "--max-faces", &TrainConfig::max_faces, "skip samples with more faces");
      fresh.add(sub, "--max-samples", &TrainConfig::max_samples, "use only the first N training samples");
      fresh.add(sub, "--checkpoint-every", &TrainConfig::checkpoint_every, "steps between checkpoints");
      fresh.add(sub, "--val-every", &TrainConfig::val_every, "steps between validation passes");
      fresh.add(sub, "--val-samples", &TrainConfig::val_samples, "validation samples per pass");
      fresh.add(sub, "--init-weights", &TrainConfig::init_weights,
                "start a new run from these weights (.tmw, .safetensors or .pt; same model config)");
      fresh.add(sub, "--seed", &TrainConfig::seed, "random seed (init, data order, augmentation)");
      fresh.add(sub, "--threads", &TrainConfig::threads, "LibTorch threads");
      sub.add_flag("--resume", a->resume, "continue the run in --out from its latest checkpoint");
      run.add(sub, "--precision", &TrainConfig::precision,
              "forward precision: bf16 autocast, fp32, or auto (default: bf16 on CUDA; on the CPU the faster, "
              "measured at the start)")
          ->check(CLI::IsMember({"auto", "bf16", "fp32"}));
      run.add_set(sub, "--no-bf16", &TrainConfig::precision, "fp32", "the same as --precision fp32");
      fresh.add_off(sub, "--no-augment", &TrainConfig::augment, "no augmentation (memorization)");
      run.add_off(sub, "-q,--quiet", &TrainConfig::progress, "no progress line");
      run.add(sub, "--device", &TrainConfig::device,
              "cpu, cuda or cuda:N (with several ranks, cuda is cuda:LOCAL_RANK); a run resumes on any device");
      sub.add_option("--export", a->export_path,
                     "write the run's latest checkpoint as a .tmw (or .safetensors) weights file for `generate` and exit");
      sub.add_option("--dtype", a->dtype, "--export precision: bf16 (half the size) or fp32")->capture_default_str();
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
          fmt::print("train: exported {} (step {}) -> {}\n", ck, step, a->export_path);
          return 0;
        }
        const DistributedEnv env = distributed_env_from_environment();
        TrainConfig cfg;
        if (a->resume && fs::exists(fs::path(a->out) / "config.json")) {
          cfg = read_run_config(a->out);
          a->run_flags.apply(cfg);  // training longer is the one change a resume takes
        } else {
          cfg = effective_config(*a);
        }
        validate(cfg);
        std::unique_ptr<ProcessGroup> group;
        if (env.world > 1) group = ProcessGroup::connect(env, training_device(cfg.device, env));
        const bool lead = env.rank == 0;
        LoadedData data = load_data(cfg, lead);
        std::signal(SIGINT, on_signal);
        std::signal(SIGTERM, on_signal);
        TrainHooks hooks;
        hooks.interrupt = &g_interrupt;
        TrainResult r = train_model(cfg, data.data, a->out, a->resume, group.get(), hooks);
        if (lead) {
          const auto& last = r.steps.empty() ? StepRecord{} : r.steps.back();
          fmt::print("train: {} at step {}/{}{}; checkpoint {}\n",
                     r.finished ? "finished" : r.converged ? "converged" : "stopped", r.step,
                     cfg.steps, r.steps.empty() ? "" : fmt::format(", last loss {:.4f}", last.loss), r.checkpoint);
        }
        // Stopped by SIGINT / SIGTERM: 130 / 143, so a script can tell it from a finished run
        // (the checkpoint is written either way and --resume continues).
        if (const int sig = g_signal.load(); sig != 0 && !r.finished) return 128 + sig;
        return 0;
      };
    });

}  // namespace
