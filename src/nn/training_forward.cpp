// Training forward: batch assembly and the reference's loss.
#include "treemesh/nn/training_forward.hpp"

#include "treemesh/nn/kv_cache.hpp"

#include <chrono>
#include <cmath>

#include "treemesh/error.hpp"

namespace treemesh {

namespace {
constexpr int64_t kIgnore = -100;  // torch cross_entropy's default ignore_index
}

TrainingBatch make_training_batch(const std::vector<const TrainingExample*>& examples, int quant_bits) {
  if (examples.empty()) fail("training batch: no examples");
  const int64_t B = int64_t(examples.size());
  const int64_t Q = int64_t{1} << quant_bits;
  int64_t N = 0;
  const int64_t P = int64_t(examples[0]->points.size());
  for (int64_t b = 0; b < B; ++b) {
    N = std::max(N, examples[b]->sequence.size());
    if (int64_t(examples[b]->points.size()) != P)
      fail("training batch: example {} has {} points, example 0 has {}", b, examples[b]->points.size(), P);
    if (examples[b]->sequence.inputs.size() != examples[b]->sequence.targets.size())
      fail("training batch: example {}: {} inputs but {} targets", b, examples[b]->sequence.inputs.size(),
           examples[b]->sequence.targets.size());
  }
  if (N == 0) fail("training batch: all sequences are empty");
  auto i64 = torch::TensorOptions().dtype(torch::kLong);
  TrainingBatch t;
  t.kind = torch::zeros({B, N}, i64);
  t.u_q = torch::zeros({B, N, 3}, i64);
  t.v_q = torch::zeros({B, N, 3}, i64);
  t.positions = torch::arange(N, i64);
  t.target_z = torch::full({B, N}, kIgnore, i64);
  t.target_y = torch::full({B, N}, kIgnore, i64);
  t.target_x = torch::full({B, N}, kIgnore, i64);
  t.force_z = torch::zeros({B, N}, i64);
  t.force_y = torch::zeros({B, N}, i64);
  t.points = torch::zeros({B, P, 3});
  t.target_kind = torch::full({B, N}, int64_t{-1}, i64);
  auto tk = t.target_kind.accessor<int64_t, 2>();
  auto kind = t.kind.accessor<int64_t, 2>();
  auto uq = t.u_q.accessor<int64_t, 3>();
  auto vq = t.v_q.accessor<int64_t, 3>();
  auto tz = t.target_z.accessor<int64_t, 2>();
  auto ty = t.target_y.accessor<int64_t, 2>();
  auto tx = t.target_x.accessor<int64_t, 2>();
  auto fz = t.force_z.accessor<int64_t, 2>();
  auto fy = t.force_y.accessor<int64_t, 2>();
  auto pts = t.points.accessor<float, 3>();
  for (int64_t b = 0; b < B; ++b) {
    const auto& ex = *examples[b];
    const int64_t V = int64_t(ex.vertices.size());
    auto vertex = [&](int32_t id, int64_t pos, const char* what) -> const IVec3& {
      if (id < 0 || id >= V)
        fail("training batch: example {} position {}: {} vertex {} out of range (mesh has {})", b, pos, what, id, V);
      const IVec3& p = ex.vertices[id];
      for (int a = 0; a < 3; ++a)
        if (p[a] < 0 || p[a] >= Q)
          fail("training batch: example {}: vertex {} coordinate {} outside the {}-bit grid", b, id, p[a], quant_bits);
      return p;
    };
    for (int64_t n = 0; n < ex.sequence.size(); ++n) {
      const EdgeIn in = ex.sequence.inputs[n];
      if (in[0] == -1 && in[1] == -1) {
        kind[b][n] = int64_t(InputKind::Sos);
      } else if (in[1] == -1) {
        kind[b][n] = int64_t(InputKind::Sos2);
        auto& u = vertex(in[0], n, "input");
        for (int a = 0; a < 3; ++a) uq[b][n][a] = u[a];
      } else {
        kind[b][n] = int64_t(InputKind::Edge);
        auto& u = vertex(in[0], n, "input");
        auto& v = vertex(in[1], n, "input");
        for (int a = 0; a < 3; ++a) uq[b][n][a] = u[a], vq[b][n][a] = v[a];
      }
      const int32_t target = ex.sequence.targets[n];
      if (target == kStop) {
        tz[b][n] = Q;
        fz[b][n] = Q - 1, fy[b][n] = Q - 1;  // the reference's clamp; masked anyway
      } else if (target == kEos) {
        tz[b][n] = Q + 1;
        fz[b][n] = Q - 1, fy[b][n] = Q - 1;
      } else {
        auto& p = vertex(target, n, "target");
        tz[b][n] = p[2], ty[b][n] = p[1], tx[b][n] = p[0];
        fz[b][n] = p[2], fy[b][n] = p[1];
        ++t.vertex_positions;
      }
      ++t.positions_counted;
    }
    for (int64_t i = 0; i < P; ++i)
      for (int a = 0; a < 3; ++a) pts[b][i][a] = ex.points[i][a];
    const auto kinds = target_kinds(ex.sequence);
    for (int64_t n = 0; n < ex.sequence.size(); ++n) tk[b][n] = int64_t(kinds[size_t(n)]);
  }
  return t;
}

namespace {
using Clock = std::chrono::steady_clock;

// Adds the seconds since `since` to *slot (when phases are recorded) and restarts the clock.
void lap(double* slot, Clock::time_point& since) {
  if (!slot) return;
  const auto now = Clock::now();
  *slot += std::chrono::duration<double>(now - since).count();
  since = now;
}
}  // namespace

LossParts training_forward(TreeMeshGPTImpl& model, const TrainingBatch& batch, const ForwardOptions& o) {
  auto dev = model.dtype_probe().device();
  ForwardPhases* ph = o.phases;
  auto t = Clock::now();
  auto points = batch.points.to(dev);
  if (o.cloud == CloudInput::Rolled) {
    if (points.size(0) < 2) fail("training forward: a rolled point cloud needs a batch of at least 2");
    points = torch::roll(points, 1, 0);
  }
  auto latents = model.encode_points(points);                                    // [B, M, L]
  if (o.cloud == CloudInput::Zero) latents = torch::zeros_like(latents);
  auto latent_l2 = latents.to(torch::kFloat).pow(2).sum(-1).mean();
  auto prefix = model.prefix_from_latents(latents);                               // [B, M, D]
  lap(ph ? &ph->encoder_s : nullptr, t);
  auto fz = batch.force_z.to(dev), fy = batch.force_y.to(dev);
  const int64_t P = prefix.size(1), N = batch.kind.size(1);
  torch::Tensor h, lz, ly, lx;
  if (o.decode) {
    if (batch.kind.size(0) != 1) fail("decode-path scoring: batch must be 1, got {}", batch.kind.size(0));
    const ModelConfig& cfg = model.config();
    KVCache cache;
    cache.allocate(cfg.depth, cfg.heads, cfg.head_dim, P + N,
                   torch::TensorOptions().dtype(model.dtype_probe().scalar_type()).device(dev));
    model.decoder->prefill(cache, prefix);
    std::vector<torch::Tensor> hs, zs, ys, xs;
    for (int64_t i = 0; i < N; ++i) {
      auto emb = model.embed_inputs(batch.kind.narrow(1, i, 1), batch.u_q.narrow(1, i, 1), batch.v_q.narrow(1, i, 1),
                                    batch.positions.narrow(0, i, 1));
      auto hi = model.decoder->step(cache, emb, P + i);
      auto zi = fz.narrow(1, i, 1), yi = fy.narrow(1, i, 1);
      hs.push_back(hi);
      zs.push_back(model.logits_z(hi).to(torch::kFloat));
      ys.push_back(model.logits_y(hi, zi).to(torch::kFloat));
      xs.push_back(model.logits_x(hi, zi, yi).to(torch::kFloat));
    }
    h = torch::cat(hs, 1), lz = torch::cat(zs, 1), ly = torch::cat(ys, 1), lx = torch::cat(xs, 1);
    lap(ph ? &ph->decoder_s : nullptr, t);
  } else {
    auto emb = model.embed_inputs(batch.kind, batch.u_q, batch.v_q, batch.positions);  // [B, N, D]
    lap(ph ? &ph->embed_s : nullptr, t);
    auto x = torch::cat({prefix, emb}, 1);  // autocast promotes: the residual stream stays fp32
    auto all = o.attention == TrainingAttention::Split ? model.decoder->forward(x, P)
                                                       : model.decoder->forward_full_mask(x, P);
    h = all.narrow(1, P, N);
    lap(ph ? &ph->decoder_s : nullptr, t);
    lz = model.logits_z(h).to(torch::kFloat);
    ly = model.logits_y(h, fz).to(torch::kFloat);
    lx = model.logits_x(h, fz, fy).to(torch::kFloat);
  }
  auto nll = [&](const torch::Tensor& logits, const torch::Tensor& target) {
    // per position, 0 where ignored; the sums over counted positions / count are the
    // reference's masked means over the batch
    return torch::nn::functional::cross_entropy(
               logits.reshape({-1, logits.size(-1)}), target.to(dev).reshape({-1}),
               torch::nn::functional::CrossEntropyFuncOptions().reduction(torch::kNone).ignore_index(kIgnore))
        .view({batch.kind.size(0), N});
  };
  LossParts out;
  out.positions = batch.positions_counted;
  out.vertex_positions = batch.vertex_positions;
  out.nll_z = nll(lz, batch.target_z);
  out.nll_y = nll(ly, batch.target_y);
  out.nll_x = nll(lx, batch.target_x);
  out.z = out.nll_z.sum() / double(std::max<int64_t>(1, out.positions));
  out.y = out.nll_y.sum() / double(std::max<int64_t>(1, out.vertex_positions));
  out.x = out.nll_x.sum() / double(std::max<int64_t>(1, out.vertex_positions));
  out.ce = out.z + out.y + out.x;
  out.latent_l2 = latent_l2;
  out.total = out.ce + kLatentL2Weight * latent_l2;
  out.hidden = h;
  if (o.keep_logits) out.logits_z = lz, out.logits_y = ly, out.logits_x = lx;
  lap(ph ? &ph->heads_s : nullptr, t);
  return out;
}

void TargetKindSums::add(const LossParts& parts, const TrainingBatch& batch) {
  auto kind = batch.target_kind.reshape({-1});
  auto z = parts.nll_z.detach().reshape({-1}).to(torch::kDouble).cpu();
  auto y = parts.nll_y.detach().reshape({-1}).to(torch::kDouble).cpu();
  auto x = parts.nll_x.detach().reshape({-1}).to(torch::kDouble).cpu();
  auto k = kind.accessor<int64_t, 1>();
  auto az = z.accessor<double, 1>(), ay = y.accessor<double, 1>(), ax = x.accessor<double, 1>();
  for (int64_t i = 0; i < kind.size(0); ++i) {
    if (k[i] < 0 || k[i] >= kTargetKinds) continue;
    count[k[i]] += 1, this->z[k[i]] += az[i], this->y[k[i]] += ay[i], this->x[k[i]] += ax[i];
  }
}

double TargetKindSums::mean(int k) const { return count[k] > 0 ? (z[k] + y[k] + x[k]) / count[k] : 0.0; }

double TargetKindSums::per_position() const {
  double n = 0, sum = 0;
  for (int k = 0; k < kTargetKinds; ++k) n += count[k], sum += z[k] + y[k] + x[k];
  return n > 0 ? sum / n : NAN;
}

}  // namespace treemesh
