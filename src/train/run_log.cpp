// A training run's log and loss plot (see run_log.hpp).
#include "run_log.hpp"

#include <algorithm>
#include <cmath>
#include <utility>
#include <fstream>
#include <string>
#include <vector>

#include "treemesh/train/loss_plot.hpp"
#include "treemesh/util/file_io.hpp"
#include "treemesh/util/json_limits.hpp"

namespace fs = std::filesystem;
using nlohmann::json;

namespace treemesh {

namespace {

// The fields every record has: its type, step, and the loss with its three parts. [O(1)]
json loss_fields(const char* type, int64_t step, double loss, double z, double y, double x) {
  return json{{"type", type}, {"step", step}, {"loss", loss}, {"z", z}, {"y", y}, {"x", x}};
}

}  // namespace

json step_json(const StepRecord& r) {
  json j = loss_fields("train", r.step, r.loss, r.z, r.y, r.x);
  j.update(json{{"latent_l2", r.latent_l2},
                {"lr", r.lr},
                {"grad_norm", r.grad_norm},
                {"tokens", r.tokens},
                {"tokens_per_s", r.tokens_per_s},
                {"seconds", r.seconds},
                {"loader_wait_s", r.wait_seconds},
                {"padded_tokens", r.padded_tokens},
                {"gflops", r.flops / 1e9 / std::max(1e-9, r.seconds)}});
  j["phases_s"] = {{"batch", r.batch_s},        {"encoder", r.encoder_s}, {"embed", r.embed_s},
                   {"decoder", r.decoder_s},    {"heads", r.heads_s},     {"backward", r.backward_s},
                   {"optimizer", r.optimizer_s}};
  return j;
}

json val_json(const ValRecord& r) {
  json j = loss_fields("val", r.step, r.loss, r.z, r.y, r.x);
  j["samples"] = r.samples;
  // a signal that was not measured (NaN) is left out
  const std::pair<const char*, double> signals[] = {{"nll_stop", r.nll_stop},
                                                    {"nll_copy", r.nll_copy},
                                                    {"nll_new", r.nll_new},
                                                    {"nll_eos", r.nll_eos},
                                                    {"gain_other_cloud", r.gain_other_cloud},
                                                    {"gain_zero_latents", r.gain_zero_latents}};
  for (const auto& [key, v] : signals)
    if (std::isfinite(v)) j[key] = v;
  return j;
}

void truncate_log(const fs::path& log, int64_t step) {
  if (!fs::exists(log)) return;
  std::ifstream in(log);
  std::string line, kept;
  while (std::getline(in, line)) {
    try {
      auto j = parse_untrusted_json(line, log.string());
      if (j.value("step", int64_t{0}) <= step) kept += line + "\n";
    } catch (const std::exception&) {
      // a torn last line of a killed run: dropped
    }
  }
  write_file_atomic(log.string(), kept);
}

void write_loss_plot(const fs::path& out) {
  std::ifstream in(out / "log.jsonl");
  LossSeries tr{"train", "#1f77b4", {}, true}, va{"validation", "#d62728", {}, false};
  std::vector<LossSeries> kinds = {
      {"val copy", "#9467bd", {}, false}, {"val new", "#8c564b", {}, false}, {"val stop", "#2ca02c", {}, false}};
  std::vector<LossSeries> gains = {{"other cloud", "#ff7f0e", {}, false}, {"zero latents", "#17becf", {}, false}};
  const char* kind_keys[] = {"nll_copy", "nll_new", "nll_stop"};
  const char* gain_keys[] = {"gain_other_cloud", "gain_zero_latents"};
  std::string line;
  while (std::getline(in, line)) {
    try {
      auto j = parse_untrusted_json(line, "log.jsonl");
      const double step = j.at("step").get<double>();
      const bool val = j.value("type", "") == "val";
      (val ? va : tr).points.emplace_back(step, j.at("loss").get<double>());
      if (!val) continue;
      for (size_t i = 0; i < kinds.size(); ++i)
        if (j.contains(kind_keys[i])) kinds[i].points.emplace_back(step, j[kind_keys[i]].get<double>());
      for (size_t i = 0; i < gains.size(); ++i)
        if (j.contains(gain_keys[i])) gains[i].points.emplace_back(step, j[gain_keys[i]].get<double>());
    } catch (const std::exception&) {
    }
  }
  const std::string name = out.filename().string();
  std::vector<LossSeries> left = {tr, va};
  for (auto& k : kinds)
    if (!k.points.empty()) left.push_back(k);
  std::string svg = loss_plot_svg(left, "treemesh train: " + name, 800, 450, "NLL per position");
  if (!gains[0].points.empty() || !gains[1].points.empty())
    svg = svg_side_by_side(
        {svg, loss_plot_svg(gains, "point-cloud gain (val NLL, other - own)", 800, 450, "nats per position", false)},
        800, 450);
  write_file_atomic((out / "loss.svg").string(), svg);
}

void append_log_record(const fs::path& log, const json& record) {
  std::ofstream(log, std::ios::app) << record.dump() << "\n";
}

}  // namespace treemesh
