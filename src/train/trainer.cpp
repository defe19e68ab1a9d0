// The training loop (see trainer.hpp for the run folder layout; its checkpoints:
// run_checkpoint.cpp, its log and plot: run_log.cpp).
#include "treemesh/util/json_limits.hpp"
#include "treemesh/train/trainer.hpp"

#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <random>
#include <numeric>

#include <nlohmann/json.hpp>
#include <torch/torch.h>

#include "treemesh/error.hpp"
#include "treemesh/mesh/io.hpp"
#include "treemesh/nn/device.hpp"
#include "treemesh/nn/model_weights.hpp"
#include "treemesh/nn/training_forward.hpp"
#include "treemesh/nn/treemeshgpt.hpp"
#include "treemesh/train/distributed.hpp"
#include "treemesh/train/loss_plot.hpp"
#include "treemesh/train/sample_loader.hpp"
#include "run_checkpoint.hpp"
#include "run_log.hpp"

namespace fs = std::filesystem;
using nlohmann::json;

namespace treemesh {

namespace {

TrainingExample to_example(PreparedSample&& s) {
  TrainingExample e;
  e.sequence = std::move(s.sequence);
  e.vertices = std::move(s.vertices);
  e.points = std::move(s.points);
  return e;
}

// Loss sums of a set of micro-batches, turned into means over all counted positions.
struct LossSums {
  double z = 0, y = 0, x = 0, latent = 0;  // z*pos, (y)*vpos, (x)*vpos, latent_l2*B
  double pos = 0, vpos = 0, samples = 0;
  void add(const LossParts& p, int64_t batch) {
    z += p.z.item<double>() * double(p.positions);
    y += p.y.item<double>() * double(p.vertex_positions);
    x += p.x.item<double>() * double(p.vertex_positions);
    latent += p.latent_l2.item<double>() * double(batch);
    pos += double(p.positions), vpos += double(p.vertex_positions), samples += double(batch);
  }
  void all_reduce(ProcessGroup* g) {
    if (!g) return;
    std::vector<torch::Tensor> t{torch::tensor({z, y, x, latent, pos, vpos, samples}, torch::kDouble)};
    g->all_reduce_sum(t);
    auto a = t[0].accessor<double, 1>();
    z = a[0], y = a[1], x = a[2], latent = a[3], pos = a[4], vpos = a[5], samples = a[6];
  }
  double mz() const { return z / std::max(1.0, pos); }
  double my() const { return y / std::max(1.0, vpos); }
  double mx() const { return x / std::max(1.0, vpos); }
  double ce() const { return mz() + my() + mx(); }
};

std::string format_duration(double s) {
  if (!(s >= 0) || s > 1e8) return "?";
  const int64_t t = int64_t(s);
  if (t >= 3600) return fmt::format("{}h{:02d}m", t / 3600, (t / 60) % 60);
  return fmt::format("{}m{:02d}s", t / 60, t % 60);
}

// Weights only from cfg.init_weights (a warm start: the optimizer stays fresh). The file's
// model must match the run's except in the number of latent queries and input points, which
// change no other weight's shape: a run with fewer queries starts from the file's first M
// learned queries (queries are exchangeable: they carry no position). [O(parameters)]
void copy_init_weights(const TrainConfig& cfg, TreeMeshGPT& model, bool lead) {
  auto init = load_model(cfg.init_weights);
  ModelConfig a = init.config, b = cfg.model;
  a.latent_queries = b.latent_queries, a.input_points = b.input_points, a.max_seq_len = b.max_seq_len;
  a.up = b.up;  // the run's data decide the frame it learns (a treemesh dataset is Z up)
  if (!(a == b))
    fail("{}: --init-weights model ({}) differs from the run's ({}) in more than latent queries and input points",
         cfg.init_weights, describe(init.config), describe(cfg.model));
  const int64_t M = cfg.model.latent_queries, file_M = init.config.latent_queries;
  if (file_M < M)
    fail("{}: --init-weights has {} latent queries, the run needs {} (a run may only use fewer)", cfg.init_weights,
         file_M, M);
  if (file_M != M && lead)
    std::fprintf(stderr, "train: %s has %lld latent queries; starting from its first %lld\n", cfg.init_weights.c_str(),
                 (long long)file_M, (long long)M);
  torch::NoGradGuard ng;
  auto src = init.model->named_parameters(true);
  for (auto& p : model->named_parameters(true)) {
    auto from = src[p.key()];
    if (p.key() == "pc_encoder.Q") from = from.narrow(0, 0, M);
    p.value().copy_(from);
  }
}

SampleOptions sample_options(const TrainConfig& cfg) {
  SampleOptions so;
  so.bits = cfg.model.quant_bits;
  so.points = cfg.model.input_points;
  so.augment = cfg.augment;
  so.noise_probability = cfg.noise_probability;
  so.max_faces = cfg.max_faces;
  return so;
}

// The fixed validation samples, un-augmented, prepared once: rank r takes every world-th of
// the first val_samples; a sample that fails to prepare is skipped with a note.
// [O(val_samples / world) sample preparations]
std::vector<TrainingExample> validation_examples(const TrainConfig& cfg, const TrainData& data, SampleOptions vo,
                                                 int rank, int world) {
  std::vector<TrainingExample> val;
  if (!data.val || cfg.val_samples == 0) return val;
  vo.augment = false;
  const int64_t n = std::min<int64_t>(cfg.val_samples, int64_t(data.val_items.size()));
  for (int64_t i = rank; i < n; i += world) {
    try {
      val.push_back(to_example(
          prepare_sample(data.val->load(data.val_items[size_t(i)]), vo, validation_sample_seed(cfg.seed, i))));
    } catch (const Error& e) {
      if (rank == 0)
        std::fprintf(stderr, "train: validation sample %s skipped: %s\n",
                     data.val->name(data.val_items[size_t(i)]).c_str(), e.what());
    }
  }
  return val;
}

// Steps per bucketing window: with bucketing (and batch > 1) the samples of bucket_steps
// consecutive steps are sorted by length together, else each step keeps its own. [O(1)]
int64_t window_steps(const TrainConfig& cfg) { return cfg.bucket && cfg.batch > 1 ? cfg.bucket_steps : 1; }

// The samples of a bucketing window, each step's share in order. Loaded when a step of a new
// window is asked for: samples [w0 S, (w0 + W) S) (S local samples per step), sorted by
// length (stable), cut into W steps of S, and those steps put in an order drawn from
// (seed, window). Every step's samples are a pure function of (seed, step): resume and data
// parallelism stay exact. [O(W S) sample loads]
struct BucketWindow {
  int64_t first_step = -1;
  std::vector<std::vector<TrainingExample>> steps;
};

void load_window(SampleLoader& loader, const TrainConfig& cfg, int64_t first_step, BucketWindow& w) {
  const int64_t W = window_steps(cfg), S = cfg.batch * cfg.accumulate;
  std::vector<TrainingExample> all;
  for (int64_t k = first_step * S; k < (first_step + W) * S; ++k) all.push_back(to_example(loader.get(k)));
  if (W > 1)
    std::stable_sort(all.begin(), all.end(), [](const TrainingExample& a, const TrainingExample& b) {
      return a.sequence.size() < b.sequence.size();
    });
  std::vector<int64_t> order(static_cast<size_t>(W), 0);
  std::iota(order.begin(), order.end(), int64_t{0});
  std::mt19937_64 rng(mix_seed({cfg.seed, 0xb0c7ull, uint64_t(first_step)}));
  for (int64_t i = W - 1; i > 0; --i) std::swap(order[size_t(i)], order[size_t(rng() % uint64_t(i + 1))]);
  w.first_step = first_step;
  w.steps.assign(size_t(W), {});
  for (int64_t i = 0; i < W; ++i)
    for (int64_t j = 0; j < S; ++j) w.steps[size_t(i)].push_back(std::move(all[size_t(order[size_t(i)] * S + j)]));
}

// The samples of one optimizer step, as `accumulate` micro-batches of `batch` (similar
// lengths together: a step's share of its window is sorted), and their counts (positions,
// vertex positions, samples) that the loss weights need. Each micro-batch's loss is weighted
// by the whole step's counts, so the grouping does not change the step's gradient.
// [O(step samples), O(window samples) at a window's first step]
std::vector<std::vector<TrainingExample>> gather_step(SampleLoader& loader, const TrainConfig& cfg, int64_t step,
                                                      LossSums& counts, BucketWindow& window) {
  const int64_t W = window_steps(cfg);
  const int64_t first = (step / W) * W;
  if (window.first_step != first) load_window(loader, cfg, first, window);
  std::vector<TrainingExample> all = std::move(window.steps[size_t(step - first)]);
  if (cfg.bucket && cfg.batch > 1)
    std::stable_sort(all.begin(), all.end(), [](const TrainingExample& a, const TrainingExample& b) {
      return a.sequence.size() < b.sequence.size();
    });
  for (auto& e : all) {
    int64_t vpos = 0;
    for (int32_t t : e.sequence.targets) vpos += t >= 0;
    counts.pos += double(e.sequence.size()), counts.vpos += double(vpos), counts.samples += 1;
  }
  std::vector<std::vector<TrainingExample>> micro(size_t(cfg.accumulate));
  for (size_t k = 0; k < all.size(); ++k) micro[k / size_t(cfg.batch)].push_back(std::move(all[k]));
  return micro;
}

// Sums the step's counts over the ranks, and with them the stop requests: a stop on one rank
// must stop every rank at the same step, or the others would wait forever in the next
// all-reduce. Returns the number of ranks that asked to stop. [O(1) + one all-reduce]
double all_reduce_counts(ProcessGroup& group, LossSums& counts, bool stop_requested) {
  std::vector<torch::Tensor> t{
      torch::tensor({counts.pos, counts.vpos, counts.samples, stop_requested ? 1.0 : 0.0}, torch::kDouble)};
  group.all_reduce_sum(t);
  auto a = t[0].accessor<double, 1>();
  counts.pos = a[0], counts.vpos = a[1], counts.samples = a[2];
  return a[3];
}

// Forward and backward of each micro-batch, its loss sums divided by the whole step's counts
// (all ranks): the gradient sum over micro-batches and ranks is then the combined batch's
// gradient. Returns this rank's loss sums. [O(step samples * forward)]
using Clock = std::chrono::steady_clock;
double seconds_since(Clock::time_point t) { return std::chrono::duration<double>(Clock::now() - t).count(); }

TrainingAttention attention_of(const TrainConfig& cfg) {
  return cfg.attention == "full" ? TrainingAttention::FullMask : TrainingAttention::Split;
}

LossSums accumulate_gradients(TreeMeshGPT& model, const std::vector<std::vector<TrainingExample>>& micro,
                              const LossSums& counts, const TrainConfig& cfg, StepRecord& r) {
  LossSums sums;
  ForwardPhases phases;
  ForwardOptions fo;
  fo.attention = attention_of(cfg);
  fo.phases = &phases;
  for (auto& mb : micro) {
    auto t = Clock::now();
    std::vector<const TrainingExample*> ptr;
    for (auto& e : mb) ptr.push_back(&e);
    auto batch = make_training_batch(ptr, cfg.model.quant_bits);
    r.batch_s += seconds_since(t);
    r.padded_tokens += batch.kind.numel();
    LossParts parts;
    {
      AutocastScope ac(cfg.precision == "bf16", model->dtype_probe().device());
      parts = training_forward(*model, batch, fo);
    }
    t = Clock::now();
    auto loss = parts.z * (double(parts.positions) / std::max(1.0, counts.pos)) +
                (parts.y + parts.x) * (double(parts.vertex_positions) / std::max(1.0, counts.vpos)) +
                kLatentL2Weight * parts.latent_l2 * (double(mb.size()) / counts.samples);
    loss.backward();
    r.backward_s += seconds_since(t);
    sums.add(parts, int64_t(mb.size()));
    for (auto& e : mb) r.flops += 3 * forward_flops(cfg.model, e.sequence.size()).total();
  }
  r.encoder_s += phases.encoder_s, r.embed_s += phases.embed_s, r.decoder_s += phases.decoder_s,
      r.heads_s += phases.heads_s;
  return sums;
}

// Every rank's gradients summed, through one flat buffer (one all-reduce). [O(parameters)]
void all_reduce_gradients(ProcessGroup& group, const std::vector<torch::Tensor>& params) {
  std::vector<torch::Tensor> grads;
  for (auto& p : params)
    if (p.grad().defined()) grads.push_back(p.grad());
  std::vector<torch::Tensor> flat;
  for (auto& g : grads) flat.push_back(g.reshape({-1}));
  std::vector<torch::Tensor> v{torch::cat(flat)};
  group.all_reduce_sum(v);
  int64_t off = 0;
  for (auto& g : grads) {
    g.copy_(v[0].narrow(0, off, g.numel()).view_as(g));
    off += g.numel();
  }
}

// The gradient norm before clipping; clips to cfg.clip when it is > 0. [O(parameters)]
double clip_gradients(const std::vector<torch::Tensor>& params, double clip) {
  if (clip > 0) return torch::nn::utils::clip_grad_norm_(params, clip);
  double sq = 0;
  for (auto& p : params)
    if (p.grad().defined()) sq += p.grad().pow(2).sum().item<double>();
  return std::sqrt(sq);
}

// The progress line: this step's losses, the tokens/s of the last 20 steps, and the ETA from
// the mean step time of this call. [O(1)]
std::string progress_line(const TrainConfig& cfg, const TrainResult& result, const StepRecord& r, double elapsed,
                          int64_t first_step) {
  const double per = elapsed / double(r.step - first_step);
  int64_t tok = 0;
  double sec = 0;
  for (size_t i = result.steps.size() > 20 ? result.steps.size() - 20 : 0; i < result.steps.size(); ++i)
    tok += result.steps[i].tokens, sec += result.steps[i].seconds;
  return fmt::format("step {}/{} loss {:.4f} (z {:.3f} y {:.3f} x {:.3f}) lr {:.2e} |g| {:.2f} {:.0f} tok/s ETA {}",
                     r.step, cfg.steps, r.loss, r.z, r.y, r.x, r.lr, r.grad_norm, double(tok) / sec,
                     format_duration(per * double(cfg.steps - r.step)));
}

// True once the mean loss of the last 10 steps is under cfg.stop_loss (> 0). [O(1)]
bool reached_stop_loss(const TrainConfig& cfg, const TrainResult& result, bool lead) {
  if (cfg.stop_loss <= 0 || result.steps.size() < 10) return false;
  double mean = 0;
  for (size_t i = result.steps.size() - 10; i < result.steps.size(); ++i) mean += result.steps[i].loss / 10;
  if (mean < cfg.stop_loss && lead) std::fprintf(stderr, "\ntrain: mean loss of the last 10 steps %.4g < stop_loss\n", mean);
  return mean < cfg.stop_loss;
}

// The model's initial weights from the run's seed (made on the CPU, so every device starts
// from the same numbers), on the run's device, in training mode. [O(parameters)]
TreeMeshGPT seeded_model(const TrainConfig& cfg, const torch::Device& device) {
  torch::manual_seed(cfg.seed);
  TreeMeshGPT model(cfg.model);
  model->to(device);
  model->train();
  return model;
}

// The validation signals of ValRecord from the by-kind sums of the own, other and zero
// point clouds and the own cloud's over the other pass's positions (summed over the ranks
// first). [O(1) + one all-reduce]
void fill_signals(TargetKindSums (&by)[4], ProcessGroup* group, ValRecord& vr) {
  std::vector<double> flat;
  for (auto& b : by)
    for (int k = 0; k < kTargetKinds; ++k) flat.insert(flat.end(), {b.count[k], b.z[k], b.y[k], b.x[k]});
  if (group) {
    std::vector<torch::Tensor> t{torch::tensor(flat, torch::kDouble)};
    group->all_reduce_sum(t);
    auto a = t[0].accessor<double, 1>();
    for (size_t i = 0; i < flat.size(); ++i) flat[i] = a[int64_t(i)];
  }
  double per_pos[4];
  for (int c = 0; c < 4; ++c) {
    for (int k = 0; k < kTargetKinds; ++k) {
      const double* f = &flat[size_t((c * kTargetKinds + k) * 4)];
      by[c].count[k] = f[0], by[c].z[k] = f[1], by[c].y[k] = f[2], by[c].x[k] = f[3];
    }
    per_pos[c] = by[c].per_position();
  }
  auto kind_mean = [&](TargetKind k) { return by[0].count[int(k)] > 0 ? by[0].mean(int(k)) : NAN; };
  vr.nll_stop = kind_mean(TargetKind::Stop), vr.nll_copy = kind_mean(TargetKind::Copy);
  vr.nll_new = kind_mean(TargetKind::New), vr.nll_eos = kind_mean(TargetKind::Eos);
  vr.gain_other_cloud = per_pos[1] - per_pos[3];  // NaN without a batch of two
  vr.gain_zero_latents = per_pos[2] - per_pos[0];
}

// One training call's state: the model and optimizer, the loader, the validation set, the
// step reached and the records.
struct TrainRun {
  const TrainConfig& cfg;
  const TrainData& data;
  const fs::path out;
  ProcessGroup* group;
  const TrainHooks& hooks;
  const int rank, world;
  const bool lead;
  const torch::Device device;
  TreeMeshGPT model;
  std::vector<torch::Tensor> params;
  torch::optim::AdamW opt;
  int64_t step = 0, last_checkpoint = -1;
  BucketWindow window;
  std::vector<TrainingExample> val;
  TrainResult result;

  TrainRun(const TrainConfig& c, const TrainData& d, const std::string& o, ProcessGroup* g, const TrainHooks& h,
           const torch::Device& dev)
      : cfg(c),
        data(d),
        out(o),
        group(g),
        hooks(h),
        rank(g ? g->rank() : 0),
        world(g ? g->world() : 1),
        lead(rank == 0),
        device(dev),
        model(seeded_model(c, device)),
        params(model->parameters()),
        opt(params, torch::optim::AdamWOptions(c.lr).betas({c.beta1, c.beta2}).weight_decay(c.weight_decay).eps(c.eps)) {}

  // Resumed from the latest checkpoint, or warm-started from cfg.init_weights at step 0;
  // every rank then holds rank 0's weights, and the log keeps the lines up to the step.
  void restore(bool resume, const std::string& out_str) {
    if (resume) {
      const std::string ck = latest_checkpoint(out_str);
      if (!ck.empty()) load_checkpoint(ck, model, opt, cfg, world, step);
      else if (lead) std::fprintf(stderr, "train: %s has no checkpoint yet; starting at step 0\n", out_str.c_str());
    }
    if (step == 0 && !cfg.init_weights.empty()) {
      copy_init_weights(cfg, model, lead);
      if (lead) std::fprintf(stderr, "train: starting from the weights in %s\n", cfg.init_weights.c_str());
    }
    if (group) {
      std::vector<torch::Tensor> p;
      for (auto& t : params) p.push_back(t.data());
      group->broadcast(p);
    }
    if (lead) {
      if (step == 0) fs::remove(out / "log.jsonl");
      else truncate_log(out / "log.jsonl", step);
    }
  }

  // The validation loss at `at_step` over every rank's share, logged and recorded.
  // [O(val samples * forward)]
  void validate_at(int64_t at_step) {
    if (!data.val || cfg.val_samples == 0) return;
    torch::NoGradGuard ng;
    model->eval();
    LossSums s;
    // signals: NLL sums by kind with [own, other, zero] clouds, and [3] the own cloud's over
    // the positions the other-cloud pass covers (batches of >= 2)
    TargetKindSums by_cloud[4];
    ForwardOptions fo;
    fo.attention = attention_of(cfg);
    // batches of at least 2 (the rolled cloud needs another mesh in the batch); the losses
    // do not depend on how the samples are grouped
    const size_t per = size_t(std::max<int64_t>(cfg.batch, cfg.val_signals ? 2 : 1));
    for (size_t i = 0; i < val.size(); i += per) {
      std::vector<const TrainingExample*> ptr;
      for (size_t j = i; j < std::min(val.size(), i + per); ++j) ptr.push_back(&val[j]);
      auto batch = make_training_batch(ptr, cfg.model.quant_bits);
      AutocastScope ac(cfg.precision == "bf16", device);
      fo.cloud = CloudInput::Own;
      auto own = training_forward(*model, batch, fo);
      s.add(own, int64_t(ptr.size()));
      if (!cfg.val_signals) continue;
      by_cloud[0].add(own, batch);
      if (ptr.size() >= 2) {
        fo.cloud = CloudInput::Rolled;
        by_cloud[1].add(training_forward(*model, batch, fo), batch);
        by_cloud[3].add(own, batch);
      }
      fo.cloud = CloudInput::Zero;
      by_cloud[2].add(training_forward(*model, batch, fo), batch);
    }
    model->train();
    s.all_reduce(group);
    ValRecord vr;
    vr.step = at_step;
    vr.z = s.mz(), vr.y = s.my(), vr.x = s.mx(), vr.loss = s.ce(), vr.samples = int64_t(s.samples);
    if (vr.samples == 0) return;
    if (cfg.val_signals) fill_signals(by_cloud, group, vr);
    if (lead) {
      append_log_record(out / "log.jsonl", val_json(vr));
      if (cfg.progress) {
        std::fprintf(stderr, "\nval  step %lld: loss %.4f (z %.4f y %.4f x %.4f) on %lld samples\n",
                     (long long)at_step, vr.loss, vr.z, vr.y, vr.x, (long long)vr.samples);
        if (cfg.val_signals)
          std::fprintf(stderr,
                       "val  step %lld: NLL/position copy %.3f new %.3f stop %.3f; point-cloud gain: other cloud "
                       "%+.3f, zero latents %+.3f\n",
                       (long long)at_step, vr.nll_copy, vr.nll_new, vr.nll_stop, vr.gain_other_cloud,
                       vr.gain_zero_latents);
      }
    }
    result.vals.push_back(vr);
    if (hooks.on_val) hooks.on_val(vr);
  }

  void checkpoint() {
    last_checkpoint = step;
    if (lead) {
      save_checkpoint(out, step, model, opt, cfg, world);
      write_loss_plot(out);
      result.checkpoint = (out / "checkpoints" / checkpoint_dir_name(step)).string();
    }
    if (group) group->barrier();
  }

  // One optimizer step on the loader's samples; false (nothing done) when a rank asked to
  // stop. [O(step samples * (forward + backward)) + parameters]
  bool optimizer_step(SampleLoader& loader, bool stop_requested, StepRecord& r) {
    const auto t0 = std::chrono::steady_clock::now();
    const double wait0 = loader.wait_seconds();
    // the whole step's samples first: the loss weights need the step's counts
    LossSums counts;
    auto micro = gather_step(loader, cfg, step, counts, window);
    if (group) {
      const double stops = all_reduce_counts(*group, counts, stop_requested);
      if (stops > 0) {
        if (lead)
          std::fprintf(stderr, "\ntrain: stop requested on %g rank(s); all ranks stop at step %lld\n", stops,
                       (long long)step);
        return false;
      }
    }
    const double lr = learning_rate(cfg, step);
    for (auto& g : opt.param_groups()) static_cast<torch::optim::AdamWOptions&>(g.options()).lr(lr);
    opt.zero_grad();
    LossSums sums = accumulate_gradients(model, micro, counts, cfg, r);
    const auto t_opt = Clock::now();
    if (group) {
      all_reduce_gradients(*group, params);
      sums.all_reduce(group);
    }
    const double grad_norm = clip_gradients(params, cfg.clip);
    opt.step();
    r.optimizer_s = seconds_since(t_opt);
    ++step;
    r.step = step;
    r.z = sums.mz(), r.y = sums.my(), r.x = sums.mx();
    r.latent_l2 = sums.latent / std::max(1.0, sums.samples);
    r.loss = r.z + r.y + r.x;
    r.lr = lr;
    r.grad_norm = grad_norm;
    r.tokens = int64_t(sums.pos);
    r.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    r.tokens_per_s = double(r.tokens) / std::max(1e-9, r.seconds);
    r.wait_seconds = loader.wait_seconds() - wait0;
    return true;
  }
};

}  // namespace

TrainConfig read_run_config(const std::string& out) {
  const std::string p = (fs::path(out) / "config.json").string();
  return train_config_from_json(read_file(p), p);
}

TrainResult train_model(const TrainConfig& cfg, const TrainData& data, const std::string& out_str, bool resume,
                        ProcessGroup* group, const TrainHooks& hooks) {
  validate(cfg);
  if (!data.train || data.train_items.empty()) fail("train: no training samples");
  init_torch_threads(cfg.threads);
  // an unusable device is refused before the run folder is made; on a GPU, the current
  // device is the run's for the whole run (each rank's CUDA context on its own GPU)
  const torch::Device device = training_device(cfg.device, group ? distributed_env_from_environment() : DistributedEnv{});
  c10::OptionalDeviceGuard on_device;
  if (device.is_cuda()) on_device.reset_device(device);
  RunFolderLock lock;
  if (!group || group->rank() == 0) lock = prepare_run_folder(out_str, cfg);
  // "auto" precision made concrete for this device (the run folder keeps the asked one, so a
  // resume on another machine chooses again)
  TrainConfig resolved = cfg;
  std::string why;
  resolved.precision = resolve_precision(cfg.precision, device, &why);
  if (cfg.progress && (!group || group->rank() == 0))
    std::fprintf(stderr, "train: precision %s (%s)\n", resolved.precision.c_str(), why.c_str());
  TrainRun run(resolved, data, out_str, group, hooks, device);
  run.restore(resume, out_str);

  const SampleOptions so = sample_options(cfg);
  SampleLoader loader(*data.train, data.train_items, so, cfg.seed, cfg.loader_threads, cfg.prefetch, run.rank,
                      run.world, cfg.batch);
  loader.start_at((run.step / window_steps(cfg)) * window_steps(cfg) * cfg.batch * cfg.accumulate);
  run.val = validation_examples(cfg, data, so, run.rank, run.world);

  const bool tty = ::isatty(fileno(stderr));
  const auto t_start = std::chrono::steady_clock::now();
  const int64_t first_step = run.step;
  int64_t calls = 0;
  bool converged = false;
  TrainResult& result = run.result;
  while (run.step < cfg.steps && !converged) {
    // with a group, a stop request travels with the step's counts (optimizer_step)
    const bool stop_requested = hooks.interrupt && hooks.interrupt->load();
    if (stop_requested && !group) break;
    if (hooks.stop_after > 0 && calls >= hooks.stop_after) break;
    StepRecord r;
    if (!run.optimizer_step(loader, stop_requested, r)) break;
    ++calls;
    result.steps.push_back(r);
    if (hooks.on_step) hooks.on_step(r);
    if (run.lead) {
      append_log_record(run.out / "log.jsonl", step_json(r));
      if (cfg.progress) {
        const double elapsed = std::chrono::duration<double>(std::chrono::steady_clock::now() - t_start).count();
        const std::string line = progress_line(cfg, result, r, elapsed, first_step);
        if (tty) std::fprintf(stderr, "\r%s\033[K", line.c_str());
        else if (r.step % 10 == 0 || r.step == cfg.steps) std::fprintf(stderr, "%s\n", line.c_str());
      }
    }
    if (run.step % cfg.val_every == 0 || run.step == cfg.steps) run.validate_at(run.step);
    converged = reached_stop_loss(cfg, result, run.lead);
    if (run.step % cfg.checkpoint_every == 0 || run.step == cfg.steps) run.checkpoint();
  }
  result.converged = converged;
  // stopped between intervals (interrupt, stop_after): keep what was done
  if (run.step > first_step && run.last_checkpoint != run.step) run.checkpoint();
  if (run.lead && tty && cfg.progress) std::fprintf(stderr, "\n");
  result.step = run.step;
  result.finished = run.step >= cfg.steps;
  return std::move(result);
}

}  // namespace treemesh
