#pragma once
// The training loop of `treemesh train`: AdamW, warm-up + schedule, gradient accumulation,
// clipping, bf16 autocast, validation, JSONL log, SVG plot, atomic resumable checkpoints,
// optional data parallelism.
//
// Run folder OUT:
//   config.json        effective TrainConfig (what --resume reads)
//   log.jsonl          {"type":"train","step":..,"loss":..,"z":..,"y":..,"x":..,"lr":..,
//                       "grad_norm":..,"tokens":..,"tokens_per_s":..,"seconds":..}
//                      and {"type":"val","step":..,"loss":..,"z":..,"y":..,"x":..}
//   loss.svg           train (raw + smoothed) and validation loss
//   checkpoint.json    {"step": N, "dir": "checkpoints/step-0000N"} (the latest complete one)
//   checkpoints/step-N/{model.pt, optimizer.pt, rng.pt, state.json}
// Sample k of the run depends only on (seed, k) (sample_loader.hpp), and the data position
// is step * samples_per_step, so a resumed run repeats exactly what an uninterrupted one does.
#include <atomic>
#include <cmath>
#include <cstdint>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "treemesh/data/training_sample.hpp"
#include "treemesh/train/train_config.hpp"

namespace treemesh {

class ProcessGroup;

struct StepRecord {
  int64_t step = 0;  // 1-based: the number of optimizer steps done
  double loss = 0, z = 0, y = 0, x = 0, latent_l2 = 0;
  double lr = 0, grad_norm = 0;
  int64_t tokens = 0;  // decoder positions in the step (all ranks)
  double tokens_per_s = 0, seconds = 0, wait_seconds = 0;
  // where the step's seconds went (this rank): batch assembly, the forward's phases,
  // backward, and clipping + optimizer (+ the gradient all-reduce with several ranks)
  double batch_s = 0, encoder_s = 0, embed_s = 0, decoder_s = 0, heads_s = 0, backward_s = 0, optimizer_s = 0;
  int64_t padded_tokens = 0;  // decoder positions computed, padding included (this rank)
  double flops = 0;           // model FLOPs of the step's samples on this rank (3x forward_flops)
};

struct ValRecord {
  int64_t step = 0;
  double loss = 0, z = 0, y = 0, x = 0;
  int64_t samples = 0;
  // with val_signals: mean NLL (z + y + x) per position by target kind, and the point-cloud
  // gains: the NLL per position with another mesh's cloud (rolled) and with zero latents,
  // minus the NLL with the mesh's own cloud (> 0: the model reads its point cloud). NaN
  // when not measured.
  double nll_stop = NAN, nll_copy = NAN, nll_new = NAN, nll_eos = NAN;
  double gain_other_cloud = NAN, gain_zero_latents = NAN;
};

struct TrainData {
  const MeshSource* train = nullptr;
  std::vector<int64_t> train_items;  // indices into *train
  const MeshSource* val = nullptr;   // may be null (no validation)
  std::vector<int64_t> val_items;
};

struct TrainHooks {
  std::function<void(const StepRecord&)> on_step;
  std::function<void(const ValRecord&)> on_val;
  const std::atomic<bool>* interrupt = nullptr;  // set -> checkpoint and return
  int64_t stop_after = 0;  // stop (with a checkpoint) after this many steps in this call
};

struct TrainResult {
  int64_t step = 0;        // optimizer steps done in total
  bool finished = false;   // reached config.steps
  bool converged = false;  // stopped early by stop_loss
  std::vector<StepRecord> steps;  // the records of this call
  std::vector<ValRecord> vals;
  std::string checkpoint;  // folder of the last checkpoint written
};

// Trains into `out`. resume: continue from out/checkpoint.json (the config comes from
// out/config.json except `steps`, which may be raised). `group` may be null (one process).
// Throws Error for unusable data or a checkpoint that does not match the config.
TrainResult train_model(const TrainConfig& config, const TrainData& data, const std::string& out,
                        bool resume, ProcessGroup* group = nullptr, const TrainHooks& hooks = {});

// Reads OUT/config.json. Throws Error "OUT/config.json: ...".
TrainConfig read_run_config(const std::string& out);

// The latest checkpoint folder of a run (from checkpoint.json), or "" when none exists.
std::string latest_checkpoint(const std::string& out, int64_t* step = nullptr);

}  // namespace treemesh
