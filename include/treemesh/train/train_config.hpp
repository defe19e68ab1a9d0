#pragma once
// Every setting of a training run. A run folder holds the effective config as config.json;
// `treemesh train --config FILE` reads one, command-line flags override it, and --resume
// reads the run's own copy. No LibTorch here.
#include <cstdint>
#include <string>
#include <vector>

#include "treemesh/model/model_config.hpp"

namespace treemesh {

struct TrainConfig {
  // data
  std::string data;                  // a built dataset folder (dataset build)
  std::vector<std::string> files;    // or: mesh files (tests, memorization)
  // and/or procedural meshes (dataset synth): "all" or a comma-separated family list. Alone,
  // item i of synth_items is drawn on demand and validation uses held-out seeds; with data
  // or files, synth_weight is the share of synthetic items in each epoch.
  std::string synth;
  double synth_weight = 0.5;
  int64_t synth_items = 1000000;
  std::string train_split = "train", val_split = "val";
  int64_t max_faces = 5500;          // samples above this (after cleaning) are skipped
  int64_t min_faces = 1;
  int64_t max_samples = 0;           // use only the first N usable training samples (0 = all)
  bool augment = true;
  double noise_probability = 0.5;
  // model
  std::string preset = "small";
  ModelConfig model = model_preset("small");  // from preset, then the "model" object
  std::string init_weights;          // a fresh run (step 0) starts from these weights (.tmw/.pt)
  // optimization
  int64_t steps = 1000;              // optimizer steps
  int64_t batch = 1;                 // samples per micro-batch per process
  int64_t accumulate = 1;            // micro-batches per optimizer step
  double lr = 1e-4, min_lr = 1e-5;   // peak and final learning rate
  std::string schedule = "cosine";   // "constant" (reference) or "cosine" after warm-up
  int64_t warmup = 100;              // linear warm-up steps
  double beta1 = 0.9, beta2 = 0.99, weight_decay = 0.01, eps = 1e-8;
  double clip = 0.5;                 // gradient-norm clip (<= 0: off)
  // The forward's precision: "bf16" autocast, "fp32", or "auto": bf16 on CUDA; on the CPU the
  // faster of the two, measured at the start of each run (resolve_precision, device.hpp).
  // Config files from before it: "bf16": true / false.
  std::string precision = "auto";
  std::string device = "cpu";        // cpu, cuda or cuda:N (with ranks: cuda is cuda:LOCAL_RANK)
  std::string attention = "split";   // "split" (skip the masked block) or "full" (masked square)
  bool bucket = true;                // with batch > 1: micro-batches of similar lengths (below)
  int64_t bucket_steps = 1;          // > 1: the samples of this many consecutive steps are sorted
                                     // by length together and cut into steps (in a seeded order)
  uint64_t seed = 0;
  double stop_loss = 0;              // > 0: stop once the mean loss of the last 10 steps is below
  // bookkeeping
  int64_t checkpoint_every = 100, val_every = 100, val_samples = 16;
  bool val_signals = true;           // validation also scores by target kind and point-cloud gain
  int64_t keep_checkpoints = 2;
  int loader_threads = 1, prefetch = 8, threads = 2;
  bool progress = true;

  int64_t samples_per_step(int world) const { return batch * accumulate * world; }
};

// JSON with every field ("model" holds the ModelConfig). [O(1)]
std::string train_config_to_json(const TrainConfig& c);
// Applies the fields present in `json` over `base` (a "preset" field resets the model to the
// preset before "model" is applied). Throws Error "WHERE: train config: ..." naming the
// field for unknown keys, wrong types or out-of-range values. [O(size)]
TrainConfig train_config_from_json(const std::string& json, const std::string& where,
                                   TrainConfig base = {});
// Throws Error naming the first unusable setting. [O(1)]
void validate(const TrainConfig& c);

// Learning rate at optimizer step `step` (0-based): linear warm-up to lr, then constant or
// cosine to min_lr at `steps`. [O(1)]
double learning_rate(const TrainConfig& c, int64_t step);

}  // namespace treemesh
