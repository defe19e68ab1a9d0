// TrainConfig JSON and the learning-rate schedule.
#include "treemesh/util/json_limits.hpp"
#include "treemesh/train/train_config.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>

#include <nlohmann/json.hpp>

#include "treemesh/data/synth.hpp"
#include "treemesh/error.hpp"

namespace treemesh {

using nlohmann::json;
using nlohmann::ordered_json;

std::string train_config_to_json(const TrainConfig& c) {
  ordered_json j;
  j["data"] = c.data;
  j["files"] = c.files;
  j["synth"] = c.synth;
  j["synth_weight"] = c.synth_weight;
  j["synth_items"] = c.synth_items;
  j["train_split"] = c.train_split;
  j["val_split"] = c.val_split;
  j["max_faces"] = c.max_faces;
  j["min_faces"] = c.min_faces;
  j["max_samples"] = c.max_samples;
  j["augment"] = c.augment;
  j["noise_probability"] = c.noise_probability;
  j["preset"] = c.preset;
  j["model"] = ordered_json::parse(config_to_json(c.model));
  j["steps"] = c.steps;
  j["batch"] = c.batch;
  j["accumulate"] = c.accumulate;
  j["lr"] = c.lr;
  j["min_lr"] = c.min_lr;
  j["schedule"] = c.schedule;
  j["warmup"] = c.warmup;
  j["beta1"] = c.beta1;
  j["beta2"] = c.beta2;
  j["weight_decay"] = c.weight_decay;
  j["eps"] = c.eps;
  j["clip"] = c.clip;
  j["precision"] = c.precision;
  j["attention"] = c.attention;
  j["bucket"] = c.bucket;
  j["bucket_steps"] = c.bucket_steps;
  j["seed"] = c.seed;
  j["stop_loss"] = c.stop_loss;
  j["init_weights"] = c.init_weights;
  j["checkpoint_every"] = c.checkpoint_every;
  j["val_every"] = c.val_every;
  j["val_samples"] = c.val_samples;
  j["val_signals"] = c.val_signals;
  j["keep_checkpoints"] = c.keep_checkpoints;
  j["loader_threads"] = c.loader_threads;
  j["prefetch"] = c.prefetch;
  j["threads"] = c.threads;
  j["device"] = c.device;
  j["progress"] = c.progress;
  return j.dump(2) + "\n";
}

TrainConfig train_config_from_json(const std::string& text, const std::string& where, TrainConfig c) {
  const json j = parse_untrusted_json(text, where + ": train config");
  if (!j.is_object()) fail("{}: train config: expected a JSON object", where);
  auto it_preset = j.find("preset");
  if (it_preset != j.end()) {
    if (!it_preset->is_string()) fail("{}: train config: 'preset' must be a string", where);
    c.preset = it_preset->get<std::string>();
    c.model = model_preset(c.preset);
  }
  for (auto it = j.begin(); it != j.end(); ++it) {
    const std::string& k = it.key();
    const json& v = it.value();
    auto need = [&](bool ok, const char* type) {
      if (!ok) fail("{}: train config: '{}' must be {}", where, k, type);
    };
    auto integer = [&](int64_t& f) { need(v.is_number_integer(), "an integer"); f = v.get<int64_t>(); };
    auto number = [&](double& f) { need(v.is_number(), "a number"); f = v.get<double>(); };
    auto boolean = [&](bool& f) { need(v.is_boolean(), "true or false"); f = v.get<bool>(); };
    auto string = [&](std::string& f) { need(v.is_string(), "a string"); f = v.get<std::string>(); };
    auto small = [&](int& f) { int64_t x; integer(x); f = int(x); };
    if (k == "preset") continue;
    else if (k == "data") string(c.data);
    else if (k == "files") {
      need(v.is_array(), "an array of paths");
      c.files.clear();
      for (auto& e : v) {
        need(e.is_string(), "an array of paths");
        c.files.push_back(e.get<std::string>());
      }
    }
    else if (k == "synth") string(c.synth);
    else if (k == "synth_weight") number(c.synth_weight);
    else if (k == "synth_items") integer(c.synth_items);
    else if (k == "train_split") string(c.train_split);
    else if (k == "val_split") string(c.val_split);
    else if (k == "max_faces") integer(c.max_faces);
    else if (k == "min_faces") integer(c.min_faces);
    else if (k == "max_samples") integer(c.max_samples);
    else if (k == "augment") boolean(c.augment);
    else if (k == "noise_probability") number(c.noise_probability);
    else if (k == "model") {
      need(v.is_object(), "an object");
      // fields missing from "model" keep the preset's values
      json merged = json::parse(config_to_json(c.model));
      for (auto m = v.begin(); m != v.end(); ++m) merged[m.key()] = m.value();
      c.model = config_from_json(merged.dump(), where);
    }
    else if (k == "steps") integer(c.steps);
    else if (k == "batch") integer(c.batch);
    else if (k == "accumulate") integer(c.accumulate);
    else if (k == "lr") number(c.lr);
    else if (k == "min_lr") number(c.min_lr);
    else if (k == "schedule") string(c.schedule);
    else if (k == "warmup") integer(c.warmup);
    else if (k == "beta1") number(c.beta1);
    else if (k == "beta2") number(c.beta2);
    else if (k == "weight_decay") number(c.weight_decay);
    else if (k == "eps") number(c.eps);
    else if (k == "clip") number(c.clip);
    else if (k == "precision") string(c.precision);
    else if (k == "bf16") {  // the key before "precision"
      need(v.is_boolean(), "true or false");
      c.precision = v.get<bool>() ? "bf16" : "fp32";
    }
    else if (k == "attention") string(c.attention);
    else if (k == "bucket") boolean(c.bucket);
    else if (k == "bucket_steps") integer(c.bucket_steps);
    else if (k == "seed") {
      need(v.is_number_unsigned() || v.is_number_integer(), "an integer");
      c.seed = v.get<uint64_t>();
    }
    else if (k == "stop_loss") number(c.stop_loss);
    else if (k == "init_weights") string(c.init_weights);
    else if (k == "checkpoint_every") integer(c.checkpoint_every);
    else if (k == "val_every") integer(c.val_every);
    else if (k == "val_samples") integer(c.val_samples);
    else if (k == "val_signals") boolean(c.val_signals);
    else if (k == "keep_checkpoints") integer(c.keep_checkpoints);
    else if (k == "loader_threads") small(c.loader_threads);
    else if (k == "prefetch") small(c.prefetch);
    else if (k == "threads") small(c.threads);
    else if (k == "device") string(c.device);
    else if (k == "progress") boolean(c.progress);
    else fail("{}: train config: unknown setting '{}'", where, k);
  }
  return c;
}

void validate(const TrainConfig& c) {
  auto need = [](bool ok, const char* what) {
    if (!ok) fail("train config: {}", what);
  };
  need(!c.data.empty() || !c.files.empty() || !c.synth.empty(),
       "no training data (--data DATASET, --files or --synth FAMILIES)");
  if (!c.synth.empty()) {
    try {
      (void)parse_synth_families(c.synth);
    } catch (const Error& e) {
      fail("train config: {}", e.what());
    }
  }
  need(c.synth_weight > 0 && c.synth_weight < 1, "synth_weight must be in (0, 1)");
  need(c.synth_items >= 1 && c.synth_items <= 100000000, "synth_items must be in 1..100000000");
  need(c.data.empty() || c.files.empty(), "give either a dataset or mesh files, not both");
  need(c.steps > 0, "steps must be > 0");
  need(c.batch > 0 && c.batch <= 4096, "batch must be in 1..4096");
  need(c.accumulate > 0 && c.accumulate <= 4096, "accumulate must be in 1..4096");
  need(c.lr > 0 && c.lr < 1, "lr must be in (0, 1)");
  need(c.min_lr >= 0 && c.min_lr <= c.lr, "min_lr must be in [0, lr]");
  need(c.schedule == "constant" || c.schedule == "cosine", "schedule must be 'constant' or 'cosine'");
  need(c.warmup >= 0, "warmup must be >= 0");
  need(c.attention == "split" || c.attention == "full", "attention must be 'split' or 'full'");
  need(c.precision == "auto" || c.precision == "bf16" || c.precision == "fp32",
       "precision must be 'auto', 'bf16' or 'fp32'");
  need(c.bucket_steps >= 1 && c.bucket_steps <= 4096, "bucket_steps must be in 1..4096");
  need(c.beta1 >= 0 && c.beta1 < 1 && c.beta2 >= 0 && c.beta2 < 1, "betas must be in [0, 1)");
  need(c.weight_decay >= 0, "weight_decay must be >= 0");
  need(c.eps > 0, "eps must be > 0");
  need(c.stop_loss >= 0, "stop_loss must be >= 0");
  need(c.max_faces > 0 && c.min_faces >= 0 && c.min_faces <= c.max_faces,
       "need 0 <= min_faces <= max_faces, max_faces > 0");
  need(c.max_samples >= 0, "max_samples must be >= 0");
  need(c.noise_probability >= 0 && c.noise_probability <= 1, "noise_probability must be in [0, 1]");
  need(c.checkpoint_every > 0, "checkpoint_every must be > 0");
  need(c.val_every > 0 && c.val_samples >= 0, "val_every must be > 0 and val_samples >= 0");
  need(c.keep_checkpoints >= 1, "keep_checkpoints must be >= 1");
  need(c.loader_threads >= 1 && c.loader_threads <= 64, "loader_threads must be in 1..64");
  need(c.prefetch >= 1 && c.prefetch <= 4096, "prefetch must be in 1..4096");
  need(c.threads >= 1 && c.threads <= 256, "threads must be in 1..256");
  need(c.device == "cpu" || c.device.rfind("cuda", 0) == 0, "device must be cpu, cuda or cuda:N");
  c.model.validate();
}

double learning_rate(const TrainConfig& c, int64_t step) {
  if (c.warmup > 0 && step < c.warmup) return c.lr * double(step + 1) / double(c.warmup);
  if (c.schedule == "constant") return c.lr;
  const double span = double(std::max<int64_t>(1, c.steps - c.warmup));
  const double t = std::clamp(double(step - c.warmup) / span, 0.0, 1.0);
  return c.min_lr + 0.5 * (c.lr - c.min_lr) * (1 + std::cos(std::numbers::pi * t));
}

}  // namespace treemesh
