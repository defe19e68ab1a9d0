#pragma once
// Options shared by the model subcommands: --model, --device, --dtype, --threads.
#include <atomic>
#include <csignal>
#include <functional>
#include <string>

#include <CLI/CLI.hpp>
#include <torch/types.h>

#include "treemesh/nn/device.hpp"  // parse_device
#include "treemesh/nn/model_weights.hpp"
#include "treemesh/model/sampler.hpp"
#include "treemesh/nn/generate.hpp"

namespace treemesh::cli {

struct ModelArgs {
  std::string model;           // path, random:PRESET[:SEED], 7bit / 9bit, or "" (the default model)
  std::string device = "cpu";  // cpu, cuda, cuda:N
  std::string dtype = "bf16";  // bf16 or fp32
  int threads = 0;             // LibTorch threads; 0: $TREEMESH_THREADS, else every core
};

// --threads N: the LibTorch / OpenMP threads of a heavy command. [O(1)]
CLI::Option* add_threads_option(CLI::App& sub, int& threads);

void add_model_options(CLI::App& sub, ModelArgs& a, const std::string& default_dtype);

// The sampling options of generate, complete and remesh (--paper, --top-k, --temperature,
// --n-eos, --greedy, --ignore-eos), written into `s` (which must outlive parsing).
void add_sampling_options(CLI::App& sub, SamplingParams& s);

// Sample k's file of --samples N: OUT_k.EXT. [O(1)]
std::string sample_path(const std::string& output, int64_t k);

// SIGINT / SIGTERM while a generation runs: they set interrupt() (generation stops and keeps
// what it has) and code() gives the exit status they ask for (130 / 143; 0 for none). The
// previous handlers come back when this goes. One at a time per process.
class StopSignals {
 public:
  StopSignals();
  ~StopSignals();
  StopSignals(const StopSignals&) = delete;
  StopSignals& operator=(const StopSignals&) = delete;
  const std::atomic<bool>* interrupt() const;
  bool stopped() const { return interrupt()->load(); }
  int code() const;

 private:
  struct sigaction old_int_{}, old_term_{};
};

// generate's progress line on stderr: redrawn in place on a terminal; on a pipe, a line when
// the first face is made (what a supervising script waits for), then one every 5 s. [O(1)]
std::function<void(const GenerateProgress&)> progress_printer(int64_t samples);

// Resolves --model (ckpt/model_lookup.hpp: resolve_model), prints the chosen file and how it was
// chosen to stderr once ("model: PATH (installed default)") unless quiet, sets the threads
// and loads it; `chosen`, when given, receives the resolved file. Throws Error.
LoadedModel load_cli_model(const ModelArgs& a, bool quiet = false, std::string* chosen = nullptr);
// The dtype decoding runs: --dtype, except "int8" for an int8 weights file loaded as bf16
// (its int8 weights decode as stored). [O(1)]
std::string decode_dtype(const ModelArgs& a, const LoadedModel& m);

}  // namespace treemesh::cli
