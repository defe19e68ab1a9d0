#pragma once
// A training run's log.jsonl (one JSON record per step and per validation) and loss.svg,
// drawn from it. Internal to the trainer.
#include <cstdint>
#include <filesystem>

#include <nlohmann/json.hpp>

#include "treemesh/train/trainer.hpp"

namespace treemesh {

// The log records of a step and of a validation (fields: train/trainer.hpp). [O(1)]
nlohmann::json step_json(const StepRecord& r);
nlohmann::json val_json(const ValRecord& r);

// Appends one record as a line. [O(record)]
void append_log_record(const std::filesystem::path& log, const nlohmann::json& record);

// Keeps the log lines up to `step` (a resumed run rewrites what came after its checkpoint);
// a torn last line of a killed run is dropped. [O(log lines)]
void truncate_log(const std::filesystem::path& log, int64_t step);

// OUT/loss.svg: the train and validation loss, and beside it the validation signals (NLL per
// position by target kind; point-cloud gains on a second panel scale). [O(log lines)]
void write_loss_plot(const std::filesystem::path& out);

}  // namespace treemesh
