// Generation loop of spec section 7 over the KV-cached decoder.
#include "treemesh/nn/generate.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <string>
#include <unordered_map>
#include <unordered_set>

#include "treemesh/error.hpp"
#include "treemesh/mesh/quantize.hpp"
#include "treemesh/mesh/weld.hpp"
#include "treemesh/model/sampler.hpp"
#include "treemesh/token/tree_sequence.hpp"

namespace treemesh {

namespace {

constexpr float kForbidden = -999.0f;  // the reference's value for masked z classes

// Canonical rotation of a face (smallest id first): same key for the same cyclic order.
uint64_t cyclic_key(Face f) {
  int r = 0;
  if (f[1] < f[r]) r = 1;
  if (f[2] < f[r]) r = 2;
  Face g{f[r], f[(r + 1) % 3], f[(r + 2) % 3]};
  return (uint64_t(uint32_t(g[0])) << 42) ^ (uint64_t(uint32_t(g[1])) << 21) ^ uint64_t(uint32_t(g[2]));
}

// The hash map key of a grid position on a Q-step grid.
int64_t position_key(const IVec3& q, int64_t Q) { return int64_t(q[0]) + Q * (int64_t(q[1]) + Q * q[2]); }

std::vector<float> to_vector(const torch::Tensor& t) {
  auto c = t.to(torch::kFloat).to(torch::kCPU).contiguous().view({-1});
  return std::vector<float>(c.data_ptr<float>(), c.data_ptr<float>() + c.numel());
}

struct Sampled {
  int32_t z_class;  // 0..Q-1 vertex z, Q STOP, Q+1 EOS
  IVec3 q{0, 0, 0};
};

// What every sample of a run shares: the model, the options, the sampler chains (built
// once) and the KV cache whose prefix they all read.
struct Shared {
  Shared(TreeMeshGPTImpl& m, const GenerateOptions& o)
      : model(m),
        opt(o),
        sp(o.sampling),
        Q(int(m.config().num_classes())),
        STOP(Q),
        EOS(Q + 1),
        max_steps(o.max_steps > 0 ? std::min(o.max_steps, m.config().max_seq_len) : m.config().max_seq_len),
        dev(m.dtype_probe().device()),
        z_chain(treemesh::z_chain(o.sampling, Q + 1, kForbidden)),
        coordinate_chain(treemesh::coordinate_chain(o.sampling)) {}
  TreeMeshGPTImpl& model;
  const GenerateOptions& opt;
  const SamplingParams& sp;
  const int Q, STOP, EOS;
  const int64_t max_steps;
  torch::Device dev;
  const SamplerChain z_chain, coordinate_chain;
  torch::TensorOptions i64 = torch::TensorOptions().dtype(torch::kLong);
  KVCache cache;
  int64_t prefix_len = 0;
  const std::chrono::steady_clock::time_point start = std::chrono::steady_clock::now();
  double elapsed() const { return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count(); }
};

// One sample: its tree decoder, vertices and faces so far, random stream and EOS bias. A
// step is begin_step (the stop rules before it, its input), the decoder (by the caller, for
// every running sample at once), then finish_step on the hidden state.
class Sequence {
 public:
  Sequence(Shared& sh, int64_t index) : sh_(sh), index_(index), rng_(sh.opt.seed + uint64_t(index)) {
    res_.mesh.bits = sh.model.config().quant_bits;
  }
  bool running() const { return running_; }
  int64_t index() const { return index_; }
  // The KV-cache slot of the current step. [O(1)]
  int64_t slot() const { return sh_.prefix_len + step_ + extra_slots_; }
  const torch::Tensor& input() const { return emb_; }  // [1, 1, D], after embed()
  // This step's input: kind, u and v grid positions (a batch embeds every sample at once).
  int64_t input_kind() const { return int64_t(kind_); }
  const IVec3& input_u() const { return u_; }
  const IVec3& input_v() const { return v_; }
  void set_input(torch::Tensor emb) { emb_ = std::move(emb); }
  // The first draw of the step, in three parts so that a batch runs each head once for all:
  // z from the raw z logits; then y and x (only when z is a vertex class). [O(Q log k)]
  Sampled draw_z(std::vector<float> raw);
  int draw_coordinate(std::vector<float> logits);
  // Starts step `step`: false (and the sample ends) when a rule stops it first. [O(1) + embedding]
  bool begin_step(int64_t step);
  enum class Next { Continue, End, Rerun };
  // The step from its hidden state h [1, 1, D]: draw, the duplicate rule, the decoder push.
  // Rerun: the reference's re-sampling wants this input decoded again at slot() + 1, handed
  // to finish_rerun. [O(head weights) per draw]
  Next finish_step(const torch::Tensor& h, Sampled first);
  Next finish_rerun(const torch::Tensor& h);
  // Replays a completion's forced targets: the decoder, vertices, faces, components and EOS
  // bias they leave, as if this sample had drawn them (their steps are not traced). [O(prefix)]
  void force(const ForcedPrefix& p);
  // Ends the sample: its faces and counts. [O(faces)]
  GenerateResult finish();
  size_t faces() const { return dec_.faces().size(); }
  size_t stack_size() const { return dec_.stack_size(); }
  int32_t components() const { return components_started_; }

 private:
  DrawContext draw_context(TreeDecoder::Phase phase) const;
  Sampled sample_xyz(const torch::Tensor& h, const DrawContext& ctx);
  int32_t vertex_target(const IVec3& q) const;
  bool repeats_a_face(int32_t target) const { return face_keys_.count(cyclic_key(dec_.candidate_face(target))) > 0; }
  // Re-draws from h at rising temperature until a new face, STOP or EOS (`s` becomes the
  // accepted draw); STOP when no try gives a new face. [O(max_resamples * head weights)]
  int32_t resample(const torch::Tensor& h, Sampled& s);
  // Accepts the step's target (EOS ends the sample). [O(1)]
  Next accept(const Sampled& s, int32_t target);
  Next end(std::string reason) {  // the sample's time is the run's until it stops
    res_.stop_reason = std::move(reason);
    res_.seconds = sh_.elapsed();
    running_ = false;
    return Next::End;
  }

  Shared& sh_;
  const int64_t index_;
  Rng rng_;
  TreeDecoder dec_;
  GenerateResult res_;
  std::unordered_map<int64_t, int32_t> vertex_of_position_;
  std::unordered_set<uint64_t> face_keys_;
  double eos_bias_ = 0;
  bool first_component_ = true, running_ = true;
  int32_t components_started_ = 0;
  int64_t step_ = 0, extra_slots_ = 0;  // extra: slots the reference's re-runs added
  TreeDecoder::Phase phase_ = TreeDecoder::Phase::ExpectA;
  torch::Tensor emb_;
  InputKind kind_ = InputKind::Sos;
  IVec3 u_{0, 0, 0}, v_{0, 0, 0};
  DrawContext first_ctx_;
  TraceStep trace_;
};

bool Sequence::begin_step(int64_t step) {
  step_ = step;
  res_.steps = step;
  if (step >= sh_.max_steps) return end("max-steps"), false;
  if (sh_.opt.interrupt && sh_.opt.interrupt->load()) return end("interrupted"), false;
  if (dec_.done()) return end("decoder done: " + dec_.error()), false;
  phase_ = dec_.phase();
  if (phase_ == TreeDecoder::Phase::ExpectA) {
    if (components_started_ > 0) eos_bias_ += sh_.sp.eos_bias_per_component, first_component_ = false;
    ++components_started_;
  }
  const EdgeIn in = dec_.next_input();
  const InputKind kind = in[0] < 0 ? InputKind::Sos : in[1] < 0 ? InputKind::Sos2 : InputKind::Edge;
  kind_ = kind;
  u_ = in[0] >= 0 ? res_.mesh.V[in[0]] : IVec3{0, 0, 0};
  v_ = in[1] >= 0 ? res_.mesh.V[in[1]] : IVec3{0, 0, 0};
  first_ctx_ = draw_context(phase_);
  if (sh_.opt.trace) {
    trace_ = TraceStep{};
    trace_.sample = index_, trace_.step = step, trace_.slot = slot();
    trace_.kind = int(kind), trace_.u = in[0], trace_.v = in[1];
  }
  return true;
}

void Sequence::force(const ForcedPrefix& p) {
  res_.mesh.V = p.mesh.V;
  for (size_t i = 0; i < p.mesh.V.size(); ++i) vertex_of_position_.emplace(position_key(p.mesh.V[i], sh_.Q), int32_t(i));
  for (int32_t t : p.sequence.targets) {
    if (dec_.phase() == TreeDecoder::Phase::ExpectA) {  // the component bookkeeping of begin_step
      if (components_started_ > 0) eos_bias_ += sh_.sp.eos_bias_per_component, first_component_ = false;
      ++components_started_;
    }
    const size_t faces_before = dec_.faces().size();
    if (!dec_.push(t)) fail("completion: the forced prefix is not a tree sequence: {}", dec_.error());
    res_.targets.push_back(t);
    for (size_t f = faces_before; f < dec_.faces().size(); ++f) face_keys_.insert(cyclic_key(dec_.faces()[f]));
  }
  res_.forced_steps = p.sequence.size();
  res_.forced_faces = int64_t(dec_.faces().size());
  res_.steps = res_.forced_steps;
}

DrawContext Sequence::draw_context(TreeDecoder::Phase phase) const {
  DrawContext c;
  c.eos_bias = eos_bias_;
  if (phase == TreeDecoder::Phase::Pop) {
    c.temperature = sh_.sp.temperature.at_pop(dec_.stack_size());
    if (sh_.sp.ignore_eos) c.forbid = {sh_.EOS};
    return c;
  }
  c.temperature = sh_.sp.temperature.start;
  // a component's first edge always gets a vertex; the first component cannot end before it
  // has one
  if (phase == TreeDecoder::Phase::ExpectC || !first_component_) c.forbid = {sh_.STOP};
  else c.forbid = {sh_.STOP, sh_.EOS};
  if (sh_.sp.ignore_eos && c.forbid.back() != sh_.EOS) c.forbid.push_back(sh_.EOS);
  return c;
}

// z from raw logits under ctx; records the trace's logits when asked. [O(Q log k)]
static int draw_z_class(const Shared& sh, std::vector<float> raw, const DrawContext& ctx, Rng& rng, double& eos_bias,
                        TraceStep* trace) {
  if (trace) {
    std::vector<int32_t> order(raw.size());
    for (size_t i = 0; i < raw.size(); ++i) order[i] = int32_t(i);
    const size_t k = std::min(order.size(), size_t(std::max(1, sh.sp.top_k > 0 ? sh.sp.top_k : 10)));
    std::partial_sort(order.begin(), order.begin() + k, order.end(),
                      [&](int32_t a, int32_t b) { return raw[a] > raw[b] || (raw[a] == raw[b] && a < b); });
    for (size_t i = 0; i < k; ++i) trace->z_top.emplace_back(order[i], raw[order[i]]);
    trace->stop_logit = raw[sh.STOP], trace->eos_logit = raw[sh.EOS];
    trace->temperature = ctx.temperature, trace->eos_bias = ctx.eos_bias;
  }
  // the EOS bias grows while EOS survives the transforms (the same transformed logits are drawn from)
  auto z = sh.z_chain.apply(std::move(raw), ctx);
  if (std::isfinite(z[sh.EOS])) eos_bias += sh.sp.eos_bias_per_step;
  return sh.z_chain.chooser(z, rng);
}

Sampled Sequence::draw_z(std::vector<float> raw) {
  Sampled s;
  s.z_class = draw_z_class(sh_, std::move(raw), first_ctx_, rng_, eos_bias_, sh_.opt.trace ? &trace_ : nullptr);
  return s;
}

int Sequence::draw_coordinate(std::vector<float> logits) {
  return sh_.coordinate_chain.sample(std::move(logits), rng_, first_ctx_);
}

Sampled Sequence::sample_xyz(const torch::Tensor& h, const DrawContext& ctx) {
  Sampled s;
  s.z_class = draw_z_class(sh_, to_vector(sh_.model.logits_z(h)), ctx, rng_, eos_bias_, nullptr);
  if (s.z_class >= sh_.Q) return s;
  auto zt = torch::full({1, 1}, int64_t(s.z_class), sh_.i64.device(sh_.dev));
  const int y = sh_.coordinate_chain.sample(to_vector(sh_.model.logits_y(h, zt)), rng_, ctx);
  auto yt = torch::full({1, 1}, int64_t(y), sh_.i64.device(sh_.dev));
  const int x = sh_.coordinate_chain.sample(to_vector(sh_.model.logits_x(h, zt, yt)), rng_, ctx);
  s.q = {x, y, s.z_class};
  return s;
}

int32_t Sequence::vertex_target(const IVec3& q) const {
  auto it = vertex_of_position_.find(position_key(q, sh_.Q));
  return it != vertex_of_position_.end() ? it->second : int32_t(res_.mesh.V.size());
}

int32_t Sequence::resample(const torch::Tensor& h, Sampled& s) {
  DrawContext ctx;
  ctx.temperature = sh_.sp.resample_temperature;
  for (int tries = 0; tries < sh_.sp.max_resamples; ++tries, ctx.temperature += sh_.sp.resample_temperature_step) {
    ctx.eos_bias = eos_bias_;
    ++trace_.resamples;
    Sampled r = sample_xyz(h, ctx);
    if (r.z_class >= sh_.Q) {
      if (r.z_class == sh_.EOS) s = r;
      else s = Sampled{sh_.STOP};
      return kStop;
    }
    const int32_t t = vertex_target(r.q);
    if (!repeats_a_face(t)) {
      s = r;
      return t;
    }
  }
  s = Sampled{sh_.STOP};
  return kStop;
}

Sequence::Next Sequence::finish_step(const torch::Tensor& h, Sampled s) {
  int32_t target = kStop;
  if (s.z_class < sh_.Q) {
    target = vertex_target(s.q);
    if (phase_ == TreeDecoder::Phase::Pop && repeats_a_face(target)) {
      // a duplicate face: STOP while the stack has work, else a re-draw
      if (dec_.stack_size() > 0) {
        s = Sampled{sh_.STOP};
        target = kStop;
      } else if (sh_.opt.reference_resampling) {
        return Next::Rerun;
      } else {
        target = resample(h, s);  // the step's cache slot is unchanged (same input)
      }
    }
  }
  return accept(s, target);
}

Sequence::Next Sequence::finish_rerun(const torch::Tensor& h) {
  ++extra_slots_;  // the cache keeps both entries of this input
  trace_.rerun = true;
  Sampled s{sh_.STOP};
  const int32_t target = resample(h, s);
  return accept(s, target);
}

Sequence::Next Sequence::accept(const Sampled& s, int32_t target) {
  if (sh_.opt.trace) {
    trace_.z = s.z_class;
    if (s.z_class < sh_.Q) trace_.y = s.q[1], trace_.x = s.q[0];
    trace_.target = s.z_class == sh_.EOS ? kEos : target;
    sh_.opt.trace(trace_);
  }
  res_.steps = step_ + 1;  // the step ran
  if (s.z_class == sh_.EOS) {
    res_.targets.push_back(kEos);
    res_.eos = true;
    return end("eos");
  }
  if (target == int32_t(res_.mesh.V.size())) {
    vertex_of_position_.emplace(position_key(s.q, sh_.Q), target);
    res_.mesh.V.push_back(s.q);
  }
  const size_t faces_before = dec_.faces().size();
  if (!dec_.push(target)) return end("decoder refused target: " + dec_.error());
  res_.targets.push_back(target);
  for (size_t f = faces_before; f < dec_.faces().size(); ++f) face_keys_.insert(cyclic_key(dec_.faces()[f]));
  if (sh_.opt.max_faces > 0 && int64_t(dec_.faces().size()) >= sh_.opt.max_faces) return end("max-faces");
  return Next::Continue;
}

GenerateResult Sequence::finish() {
  if (running_) end("max-steps");
  res_.interrupted = res_.stop_reason == "interrupted";
  res_.mesh.F = dec_.faces();
  return std::move(res_);
}

// The batched run: every running sample's step through the decoder at once.
class Generation {
 public:
  Generation(TreeMeshGPTImpl& model, const torch::Tensor& points, const GenerateOptions& opt);
  std::vector<GenerateResult> run();

 private:
  // The first draw of every sample of a step: the z head over all rows h [A, 1, D], then the
  // y and x heads over the rows whose z is a vertex class. [O(head weights + A Q log k)]
  std::vector<Sampled> draw_batch(const std::vector<Sequence*>& batch, const torch::Tensor& h);
  void report(int64_t steps) const;
  double elapsed() const { return sh_.elapsed(); }
  // A completion's forced positions through the decoder into the shared cache slots after the
  // point prefix, in a few batched passes. [O(depth L (D^2 + (P + L) D))]
  void force_prefix(const ForcedPrefix& p);

  Shared sh_;
  std::vector<Sequence> seqs_;
  int64_t tokens_ = 0;
  int64_t first_step_ = 0;  // the forced steps of a completion come before
};

Generation::Generation(TreeMeshGPTImpl& model, const torch::Tensor& points, const GenerateOptions& opt)
    : sh_(model, opt) {
  if (points.dim() != 2 || points.size(1) != 3) fail("generate: points must be [N, 3], got {} dims", points.dim());
  if (opt.samples < 1 || opt.samples > kDecodeBatchRows)
    fail("generate: samples must be in 1..{}, got {}", kDecodeBatchRows, opt.samples);
  sh_.sp.validate();
  const ModelConfig& cfg = model.config();
  // the prefix once, for every sample
  auto prefix = model.prefix_from_latents(model.encode_points(points.unsqueeze(0).to(sh_.dev)));
  sh_.prefix_len = prefix.size(1);
  const ForcedPrefix* forced = opt.prefix;
  first_step_ = forced ? forced->sequence.size() : 0;
  if (forced && first_step_ >= sh_.max_steps)
    fail("completion: the partial mesh's sequence has {} positions, which leaves no room under the {} decoder "
         "positions allowed ({})", first_step_, sh_.max_steps, opt.max_steps > 0 ? "--max-steps" : "the model's limit");
  // the reference's re-runs take a slot each, at most one per step (slots never touched cost
  // no memory)
  const int64_t steps_slots = sh_.max_steps * (opt.reference_resampling ? 2 : 1);
  sh_.cache.allocate(cfg.depth, cfg.heads, cfg.head_dim, sh_.prefix_len + steps_slots,
                     torch::TensorOptions().dtype(model.dtype_probe().scalar_type()).device(sh_.dev), opt.samples,
                     sh_.prefix_len + first_step_);
  model.decoder->prefill(sh_.cache, prefix);
  if (forced) force_prefix(*forced);
  for (int64_t k = 0; k < opt.samples; ++k) {
    seqs_.emplace_back(sh_, k);
    if (forced) seqs_.back().force(*forced);
  }
}

void Generation::force_prefix(const ForcedPrefix& p) {
  const int64_t L = p.sequence.size();
  auto kind = torch::empty({1, L}, sh_.i64), u = torch::zeros({1, L, 3}, sh_.i64), v = torch::zeros({1, L, 3}, sh_.i64);
  auto* kp = kind.data_ptr<int64_t>();
  auto* up = u.data_ptr<int64_t>();
  auto* vp = v.data_ptr<int64_t>();
  for (int64_t i = 0; i < L; ++i) {
    const EdgeIn& in = p.sequence.inputs[size_t(i)];
    kp[i] = int64_t(in[0] < 0 ? InputKind::Sos : in[1] < 0 ? InputKind::Sos2 : InputKind::Edge);
    for (int c = 0; c < 3; ++c) {
      if (in[0] >= 0) up[3 * i + c] = p.mesh.V[size_t(in[0])][c];
      if (in[1] >= 0) vp[3 * i + c] = p.mesh.V[size_t(in[1])][c];
    }
  }
  // in chunks, so that a chunk's scores over the cache stay small ([heads, chunk, slots])
  constexpr int64_t kChunk = 256;
  for (int64_t s = 0; s < L; s += kChunk) {
    const int64_t n = std::min(kChunk, L - s);
    auto emb = sh_.model.embed_inputs(kind.narrow(1, s, n).to(sh_.dev), u.narrow(1, s, n).to(sh_.dev),
                                      v.narrow(1, s, n).to(sh_.dev), torch::arange(s, s + n, sh_.i64).to(sh_.dev));
    sh_.model.decoder->step(sh_.cache, emb, sh_.prefix_len + s);
  }
}

std::vector<Sampled> Generation::draw_batch(const std::vector<Sequence*>& batch, const torch::Tensor& h) {
  const int64_t A = int64_t(batch.size());
  std::vector<Sampled> draws(static_cast<size_t>(A));
  auto zl = sh_.model.logits_z(h).to(torch::kFloat).to(torch::kCPU).contiguous();  // [A, 1, Q + 2]
  std::vector<int64_t> vertex_rows;
  for (int64_t b = 0; b < A; ++b) {
    draws[b] = batch[b]->draw_z(to_vector(zl[b]));
    if (draws[b].z_class < sh_.Q) vertex_rows.push_back(b);
  }
  if (vertex_rows.empty()) return draws;
  const int64_t n = int64_t(vertex_rows.size());
  auto idx = torch::tensor(vertex_rows, sh_.i64).to(sh_.dev);
  auto hv = n == A ? h : h.index_select(0, idx);
  auto zt = torch::empty({n, 1}, sh_.i64);
  for (int64_t r = 0; r < n; ++r) zt[r][0] = int64_t(draws[vertex_rows[r]].z_class);
  zt = zt.to(sh_.dev);
  auto yl = sh_.model.logits_y(hv, zt).to(torch::kFloat).to(torch::kCPU).contiguous();
  auto yt = torch::empty({n, 1}, sh_.i64);
  for (int64_t r = 0; r < n; ++r) {
    Sampled& d = draws[vertex_rows[r]];
    d.q[1] = batch[vertex_rows[r]]->draw_coordinate(to_vector(yl[r]));
    yt[r][0] = int64_t(d.q[1]);
  }
  auto xl = sh_.model.logits_x(hv, zt, yt.to(sh_.dev)).to(torch::kFloat).to(torch::kCPU).contiguous();
  for (int64_t r = 0; r < n; ++r) {
    Sampled& d = draws[vertex_rows[r]];
    d.q[0] = batch[vertex_rows[r]]->draw_coordinate(to_vector(xl[r]));
    d.q[2] = d.z_class;
  }
  return draws;
}

void Generation::report(int64_t steps) const {
  const Sequence* shown = nullptr;
  int64_t running = 0;
  for (const Sequence& s : seqs_)
    if (s.running()) running += 1, shown = shown ? shown : &s;
  if (!shown) shown = &seqs_.front();
  const double t = elapsed();
  GenerateProgress p{steps, int64_t(shown->faces()), int64_t(shown->stack_size()), shown->components(), t,
                     double(tokens_) / std::max(1e-9, t), running};
  sh_.opt.progress(p);
}

std::vector<GenerateResult> Generation::run() {
  double last_report = 0;
  int64_t step = first_step_;
  for (;; ++step) {
    std::vector<Sequence*> batch;
    for (Sequence& s : seqs_)
      if (s.running() && s.begin_step(step)) batch.push_back(&s);
    if (batch.empty()) break;
    const int64_t A = int64_t(batch.size());
    DecodeRows rows;
    auto kind = torch::empty({A, 1}, sh_.i64), u = torch::empty({A, 1, 3}, sh_.i64), v = torch::empty({A, 1, 3}, sh_.i64);
    for (int64_t b = 0; b < A; ++b) {
      const Sequence& s = *batch[b];
      rows.sequence.push_back(s.index());
      rows.slot.push_back(s.slot());
      kind[b][0] = s.input_kind();
      for (int c = 0; c < 3; ++c) u[b][0][c] = int64_t(s.input_u()[c]), v[b][0][c] = int64_t(s.input_v()[c]);
    }
    // every running sample's input, decoder step and heads at once (each row as alone)
    auto emb = sh_.model.embed_inputs(kind, u, v, torch::full({1}, step, sh_.i64));
    for (int64_t b = 0; b < A; ++b) batch[b]->set_input(emb.narrow(0, b, 1));
    auto h = sh_.model.decoder->step_rows(sh_.cache, emb, rows);
    const std::vector<Sampled> draws = draw_batch(batch, h);
    for (int64_t b = 0; b < A; ++b) {
      Sequence& s = *batch[b];
      if (s.finish_step(h.narrow(0, b, 1), draws[b]) == Sequence::Next::Rerun) {
        const DecodeRows again{{s.index()}, {s.slot() + 1}};
        s.finish_rerun(sh_.model.decoder->step_rows(sh_.cache, s.input(), again));
      }
    }
    tokens_ += int64_t(batch.size());
    if (sh_.opt.progress && elapsed() - last_report > 0.5) {
      last_report = elapsed();
      report(step + 1);
    }
  }
  if (sh_.opt.progress) report(step);
  std::vector<GenerateResult> out;
  for (Sequence& s : seqs_) out.push_back(s.finish());
  return out;
}

}  // namespace

GenerateResult generate_mesh(TreeMeshGPTImpl& model, const torch::Tensor& points, const GenerateOptions& opt) {
  if (opt.samples != 1) fail("generate_mesh: one sample (use generate_meshes for {})", opt.samples);
  return std::move(generate_meshes(model, points, opt).front());
}

std::vector<GenerateResult> generate_meshes(TreeMeshGPTImpl& model, const torch::Tensor& points,
                                            const GenerateOptions& opt) {
  torch::NoGradGuard no_grad;
  return Generation(model, points, opt).run();
}

Mesh assemble_output(const QuantMesh& m) {
  Mesh out;
  std::vector<int32_t> remap(m.V.size(), -1);
  const Weld cells = weld_positions(m.V);  // merge equal positions into their first vertex
  std::vector<int32_t> canon(m.V.size());
  for (size_t i = 0; i < m.V.size(); ++i) canon[i] = cells.first[cells.remap[i]];
  std::unordered_set<uint64_t> seen;
  for (const Face& f0 : m.F) {
    bool bad = false;
    Face f;
    for (int c = 0; c < 3; ++c) {
      if (f0[c] < 0 || size_t(f0[c]) >= m.V.size()) bad = true;
      else f[c] = canon[f0[c]];
    }
    if (bad || f[0] == f[1] || f[1] == f[2] || f[0] == f[2]) continue;  // degenerate
    std::array<int32_t, 3> s = f;
    std::sort(s.begin(), s.end());
    uint64_t key = (uint64_t(uint32_t(s[0])) << 42) ^ (uint64_t(uint32_t(s[1])) << 21) ^ uint64_t(uint32_t(s[2]));
    if (!seen.insert(key).second) continue;  // same corner set as an earlier face
    Face g;
    for (int c = 0; c < 3; ++c) {
      int32_t& r = remap[f[c]];
      if (r < 0) {
        r = int32_t(out.V.size());
        const auto& q = m.V[f[c]];
        out.V.push_back({dequantize_coord(q[0], m.bits), dequantize_coord(q[1], m.bits), dequantize_coord(q[2], m.bits)});
      }
      g[c] = r;
    }
    out.F.push_back(g);
  }
  return out;
}

}  // namespace treemesh
