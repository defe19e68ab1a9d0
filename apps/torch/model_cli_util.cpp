// Shared model CLI helpers.
#include "model_cli_util.hpp"

#include "treemesh/nn/treemeshgpt.hpp"

#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <cstdio>
#include <string>


#include <fmt/format.h>

#include "treemesh/error.hpp"
#include "treemesh/nn/device.hpp"
#include "treemesh/nn/generation_pipeline.hpp"
#include "treemesh/ckpt/model_lookup.hpp"
#include "treemesh/util/install_paths.hpp"

namespace treemesh::cli {

CLI::Option* add_threads_option(CLI::App& sub, int& threads) {
  return sub.add_option("--threads", threads, "LibTorch threads (0: $TREEMESH_THREADS, else every core)")
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
}

std::string sample_path(const std::string& output, int64_t k) {
  const std::filesystem::path p(output);
  return (p.parent_path() / (p.stem().string() + "_" + std::to_string(k) + p.extension().string())).string();
}

namespace {
std::atomic<int> g_signal{0};
std::atomic<bool> g_interrupt{false};
extern "C" void on_stop_signal(int sig) {
  g_signal.store(sig);
  g_interrupt.store(true);
}
}  // namespace

StopSignals::StopSignals() {
  g_signal.store(0);
  g_interrupt.store(false);
  struct sigaction act {};
  act.sa_handler = on_stop_signal;
  sigemptyset(&act.sa_mask);
  sigaction(SIGINT, &act, &old_int_);
  sigaction(SIGTERM, &act, &old_term_);
}

StopSignals::~StopSignals() {
  sigaction(SIGINT, &old_int_, nullptr);
  sigaction(SIGTERM, &old_term_, nullptr);
}

const std::atomic<bool>* StopSignals::interrupt() const { return &g_interrupt; }

int StopSignals::code() const {
  const int sig = g_signal.load();
  return sig != 0 ? 128 + sig : 0;
}

std::function<void(const GenerateProgress&)> progress_printer(int64_t samples) {
  const bool tty = ::isatty(STDERR_FILENO) == 1;
  auto last_line = std::make_shared<std::chrono::steady_clock::time_point>(std::chrono::steady_clock::now());
  auto first_face_shown = std::make_shared<bool>(false);
  return [tty, last_line, first_face_shown, samples](const GenerateProgress& p) {
    if (!tty) {
      auto now = std::chrono::steady_clock::now();
      if (!*first_face_shown) {
        if (p.faces == 0) return;
        *first_face_shown = true;
      } else if (now - *last_line < std::chrono::seconds(5)) {
        return;
      }
      *last_line = now;
    }
    const std::string running =
        samples > 1 ? fmt::format(" | {} of {} samples running", p.running, samples) : std::string();
    std::fprintf(stderr, "%sfaces %lld | steps %lld | %.1f tokens/s | stack %lld | components %lld%s%s", tty ? "\r" : "",
                 (long long)p.faces, (long long)p.steps, p.tokens_per_second, (long long)p.stack_depth,
                 (long long)p.components, running.c_str(), tty ? "   " : "\n");
    std::fflush(stderr);
  };
}

void add_sampling_options(CLI::App& sub, SamplingParams& sampler) {
  SamplingParams* s = &sampler;
  // Sampling. CLI11 runs option callbacks in the order they are added, so --paper (which
  // replaces the whole SamplingParams) is added first and the options below refine it,
  // wherever they stand on the command line.
  sub.add_flag_callback("--paper", [s] { *s = SamplingParams::paper(); },
                        "paper settings: top-k 5, pop temperatures 1 / 0.4 / 0.2 at stack 10 / 30");
  sub.add_option("--top-k", s->top_k, "z, y and x draw from their k largest logits (0: all)")
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
  sub.add_option_function<double>(
         "--temperature", [s](double t) { s->temperature = TemperatureSchedule::constant(t); },
         "one temperature at every step (default: 1 at component starts, 0.7 / 0.5 / 0.2 at pops by stack "
         "depth < 10 / < 100 / more)")
      ->check(CLI::PositiveNumber);
  sub.add_option("--n-eos", s->eos_bias_per_component, "EOS logit bias added per new component")
      ->capture_default_str();
  sub.add_flag("--greedy", s->greedy, "argmax decoding (no sampling)");
  sub.add_flag("--ignore-eos", s->ignore_eos, "never end by EOS: run to --max-steps / --max-faces");
}

void add_model_options(CLI::App& sub, ModelArgs& a, const std::string& default_dtype) {
  a.dtype = default_dtype;
  sub.add_option("--model,-m", a.model,
                 "weights: a .pt (reference) or .tmw file, 7bit / 9bit (the published checkpoints in "
                 "$TREEMESH_MODEL_DIR), or random:PRESET[:SEED]; default: $TREEMESH_MODEL, else the bundled model");
  sub.add_option("--device", a.device, "cpu or cuda[:N]")->capture_default_str();
  sub.add_option("--dtype", a.dtype,
                 "weights dtype for inference: bf16, fp32, or int8 (bf16 with int8 decode weights, one scale per "
                 "row: half the bytes a decode step reads; CPU with AVX512-BF16). An int8 weights file "
                 "(convert-weights --dtype int8) decodes as int8 in bf16 too; fp32 runs its dequantized weights")
      ->check(CLI::IsMember({"bf16", "fp32", "int8"}))
      ->capture_default_str();
  add_threads_option(sub, a.threads);
}

LoadedModel load_cli_model(const ModelArgs& a, bool quiet, std::string* chosen) {
  init_torch_threads(a.threads);
  ModelChoice choice = resolve_model(a.model);
  if (!quiet) std::fprintf(stderr, "model: %s (%s)\n", choice.path.c_str(), choice.source.c_str());
  if (chosen) *chosen = choice.path;
  LoadedModel loaded = load_inference_model(choice.path, a.dtype, parse_device(a.device));
  if (!quiet && loaded.int8_tensors > 0)
    std::fprintf(stderr, "model: %lld int8 weight tensors from the file decode as int8 (per-row scales)\n",
                 (long long)loaded.int8_tensors);
  return loaded;
}

std::string decode_dtype(const ModelArgs& a, const LoadedModel& m) { return decoding_dtype(a.dtype, m); }

}  // namespace treemesh::cli
