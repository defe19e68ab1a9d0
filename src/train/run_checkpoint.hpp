#pragma once
// A training run's folder and checkpoints (the layout: train/trainer.hpp). A checkpoint is
// written into checkpoints/.tmp-step-N-PID and renamed to checkpoints/step-N when complete,
// then checkpoint.json is replaced to name it: a run killed at any moment leaves the previous
// checkpoint whole. Internal to the trainer.
#include <torch/torch.h>

#include <cstdint>
#include <filesystem>
#include <string>
#include <utility>

#include "treemesh/nn/treemeshgpt.hpp"
#include "treemesh/train/train_config.hpp"

namespace treemesh {

// "step-00000042": the folder name of step 42's checkpoint. [O(1)]
std::string checkpoint_dir_name(int64_t step);

// The run folder's lock: OUT/train.lock, flock'ed for the life of the run and holding the
// run's PID, so a second `train` on one folder is refused before it touches anything (two
// runs would interleave log lines and overwrite each other's checkpoints). The kernel drops
// the lock when the process dies, however it dies: a stale file locks nothing.
class RunFolderLock {
 public:
  RunFolderLock() = default;
  // Takes the lock or throws Error naming the holder's PID. [O(1)]
  explicit RunFolderLock(const std::filesystem::path& out);
  RunFolderLock(RunFolderLock&& o) noexcept : fd_(o.fd_) { o.fd_ = -1; }
  RunFolderLock& operator=(RunFolderLock&& o) noexcept {
    std::swap(fd_, o.fd_);
    return *this;
  }
  RunFolderLock(const RunFolderLock&) = delete;
  RunFolderLock& operator=(const RunFolderLock&) = delete;
  ~RunFolderLock();

 private:
  int fd_ = -1;
};

// The run folder before step 1: created and locked (RunFolderLock), rid of the temporary
// folders of a run killed while saving a checkpoint, with this run's config.json. Returns
// the lock, held until the run ends. [O(files in checkpoints/)]
RunFolderLock prepare_run_folder(const std::filesystem::path& out, const TrainConfig& cfg);

// Step `step`'s checkpoint of `model` and `opt` (and the CPU generator's state) under OUT,
// then checkpoint.json; keeps the newest cfg.keep_checkpoints. A full disk is one Error that
// keeps the previous checkpoint. [O(parameters)]
void save_checkpoint(const std::filesystem::path& out, int64_t step, TreeMeshGPT& model, torch::optim::AdamW& opt,
                     const TrainConfig& cfg, int world);

// Loads the checkpoint folder `ckpt` into model, opt and the CPU generator, and its step.
// Throws Error when its model config or samples per step differ from the run's. [O(parameters)]
void load_checkpoint(const std::filesystem::path& ckpt, TreeMeshGPT& model, torch::optim::AdamW& opt,
                     const TrainConfig& cfg, int world, int64_t& step);

}  // namespace treemesh
