// Generation loop of spec section 7 over the KV-cached decoder.
#include "treemesh/model/generate.hpp"

#include <chrono>
#include <unordered_map>
#include <unordered_set>

#include "treemesh/error.hpp"
#include "treemesh/mesh/quantize.hpp"
#include "treemesh/mesh/weld.hpp"
#include "treemesh/model/sampler.hpp"
#include "treemesh/token/tree_sequence.hpp"

namespace treemesh {

double stack_temperature(size_t n, bool paper) {
  if (paper) return n < 10 ? 1.0 : n < 30 ? 0.4 : 0.2;
  return n < 10 ? 0.7 : n < 100 ? 0.5 : 0.2;
}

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

std::vector<float> to_vector(const torch::Tensor& t) {
  auto c = t.to(torch::kFloat).to(torch::kCPU).contiguous().view({-1});
  return std::vector<float>(c.data_ptr<float>(), c.data_ptr<float>() + c.numel());
}

struct Sampled {
  int32_t z_class;  // 0..Q-1 vertex z, Q STOP, Q+1 EOS
  IVec3 q{0, 0, 0};
};

}  // namespace

GenerateResult generate_mesh(TreeMeshGPTImpl& model, const torch::Tensor& points, const GenerateOptions& opt) {
  torch::NoGradGuard no_grad;
  const ModelConfig& cfg = model.config();
  const int Q = int(cfg.num_classes()), STOP = Q, EOS = Q + 1;
  const int top_k = opt.paper ? 5 : 10;
  const int64_t max_steps = opt.max_steps > 0 ? std::min(opt.max_steps, cfg.max_seq_len) : cfg.max_seq_len;
  if (points.dim() != 2 || points.size(1) != 3) fail("generate: points must be [N, 3], got {} dims", points.dim());
  auto start = std::chrono::steady_clock::now();
  auto elapsed = [&] { return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count(); };

  // prefix once
  auto dev = model.dtype_probe().device();
  auto dtype = model.dtype_probe().scalar_type();
  auto prefix = model.prefix_from_latents(model.encode_points(points.unsqueeze(0).to(dev)));
  const int64_t P = prefix.size(1);
  KVCache cache;
  cache.allocate(cfg.depth, cfg.heads, cfg.head_dim, P + max_steps, torch::TensorOptions().dtype(dtype).device(dev));
  model.decoder->prefill(cache, prefix);

  GenerateResult res;
  res.mesh.bits = cfg.quant_bits;
  std::unordered_map<int64_t, int32_t> vertex_of_position;
  std::unordered_set<uint64_t> face_keys;
  TreeDecoder dec;
  Rng rng(opt.seed);
  double n_eos = 0;
  bool first_component = true;
  int32_t components_started = 0;
  double last_report = 0;
  auto i64 = torch::TensorOptions().dtype(torch::kLong);

  auto position_key = [&](const IVec3& q) { return int64_t(q[0]) + int64_t(Q) * (int64_t(q[1]) + int64_t(Q) * q[2]); };
  auto vertex_q = [&](int32_t id) -> IVec3 { return id >= 0 ? res.mesh.V[id] : IVec3{0, 0, 0}; };

  // z, then y and x if z is a vertex class. `forbid` are z classes set to kForbidden.
  auto sample_xyz = [&](const torch::Tensor& h, double temperature, const std::vector<int>& forbid) {
    std::vector<float> lz = to_vector(model.logits_z(h));
    Sampled s;
    if (opt.greedy) {
      for (int c : forbid) lz[c] = kForbidden;
      s.z_class = choose_greedy()(lz, rng);
    } else {
      SamplerChain zc;
      zc.transforms = {add_bias(EOS, n_eos), divide_by_temperature(temperature)};
      if (!forbid.empty()) zc.transforms.push_back(set_value(forbid, kForbidden));
      zc.transforms.push_back(keep_top_k(top_k));
      // n_eos grows while EOS is among the top-k (computed on the same transformed logits)
      auto t = lz;
      for (auto& f : zc.transforms) f(t);
      if (std::isfinite(t[EOS])) n_eos += 0.001;
      zc.chooser = choose_eos_rule(EOS);
      s.z_class = zc.chooser(t, rng);
    }
    if (s.z_class >= Q) return s;
    SamplerChain yc;
    if (opt.greedy) {
      yc.chooser = choose_greedy();
    } else {
      yc.transforms = {divide_by_temperature(temperature), keep_top_k(top_k)};
    }
    auto zt = torch::full({1, 1}, int64_t(s.z_class), i64.device(dev));
    int y = yc.sample(to_vector(model.logits_y(h, zt)), rng);
    auto yt = torch::full({1, 1}, int64_t(y), i64.device(dev));
    int x = yc.sample(to_vector(model.logits_x(h, zt, yt)), rng);
    s.q = {x, y, s.z_class};
    return s;
  };

  int64_t step = 0;
  for (; step < max_steps; ++step) {
    if (opt.interrupt && opt.interrupt->load()) {
      res.interrupted = true;
      res.stop_reason = "interrupted";
      break;
    }
    if (dec.done()) {
      res.stop_reason = "decoder done: " + dec.error();
      break;
    }
    const auto phase = dec.phase();
    if (phase == TreeDecoder::Phase::ExpectA) {
      if (components_started > 0) n_eos += opt.n_eos_per_component, first_component = false;
      ++components_started;
    }
    // input embedding for this position
    const EdgeIn in = dec.next_input();
    InputKind kind = in[0] < 0 ? InputKind::Sos : in[1] < 0 ? InputKind::Sos2 : InputKind::Edge;
    IVec3 uq = vertex_q(in[0]), vq = vertex_q(in[1]);
    auto kt = torch::full({1, 1}, int64_t(kind), i64);
    auto ut = torch::tensor({int64_t(uq[0]), int64_t(uq[1]), int64_t(uq[2])}, i64).view({1, 1, 3});
    auto vt = torch::tensor({int64_t(vq[0]), int64_t(vq[1]), int64_t(vq[2])}, i64).view({1, 1, 3});
    auto pos = torch::full({1}, step, i64);
    auto emb = model.embed_inputs(kt, ut, vt, pos);
    auto h = model.decoder->step(cache, emb, P + step);

    // temperature and masks by phase
    double temperature = 1.0;
    std::vector<int> forbid;
    if (phase == TreeDecoder::Phase::Pop) {
      temperature = stack_temperature(dec.stack_size(), opt.paper);
    } else if (phase == TreeDecoder::Phase::ExpectC) {
      forbid = {STOP};  // a component's first edge always gets a vertex
    } else {
      forbid = first_component ? std::vector<int>{STOP, EOS} : std::vector<int>{STOP};
      if (phase == TreeDecoder::Phase::ExpectB && !first_component) forbid = {STOP};
    }
    Sampled s = sample_xyz(h, temperature, forbid);
    if (s.z_class == EOS) {
      res.targets.push_back(kEos);
      res.eos = true;
      res.stop_reason = "eos";
      ++step;
      break;
    }
    int32_t target = kStop;
    if (s.z_class < Q) {
      auto it = vertex_of_position.find(position_key(s.q));
      target = it != vertex_of_position.end() ? it->second : int32_t(res.mesh.V.size());
      if (phase == TreeDecoder::Phase::Pop && face_keys.count(cyclic_key(dec.candidate_face(target)))) {
        if (dec.stack_size() > 0) {
          target = kStop;  // duplicate face while the stack still has work: STOP
        } else {
          // empty stack: re-sample the same position at rising temperature; the cache slot
          // of this step is unchanged (same input), so nothing needs rewriting
          double tt = 0.5;
          bool resolved = false;
          for (int tries = 0; tries < opt.max_resamples && !resolved; ++tries, tt += 0.1) {
            Sampled r = sample_xyz(h, tt, {});
            if (r.z_class >= Q) {
              if (r.z_class == EOS) s = r;
              target = kStop;
              resolved = true;
              break;
            }
            auto jt = vertex_of_position.find(position_key(r.q));
            int32_t t2 = jt != vertex_of_position.end() ? jt->second : int32_t(res.mesh.V.size());
            if (!face_keys.count(cyclic_key(dec.candidate_face(t2)))) {
              s = r;
              target = t2;
              resolved = true;
            }
          }
          if (!resolved) target = kStop;
          if (s.z_class == EOS) {
            res.targets.push_back(kEos);
            res.eos = true;
            res.stop_reason = "eos";
            ++step;
            break;
          }
        }
      }
      if (target == int32_t(res.mesh.V.size())) {
        vertex_of_position.emplace(position_key(s.q), target);
        res.mesh.V.push_back(s.q);
      }
    }
    const size_t faces_before = dec.faces().size();
    if (!dec.push(target)) {
      res.stop_reason = "decoder refused target: " + dec.error();
      ++step;
      break;
    }
    res.targets.push_back(target);
    for (size_t f = faces_before; f < dec.faces().size(); ++f) face_keys.insert(cyclic_key(dec.faces()[f]));
    if (opt.max_faces > 0 && int64_t(dec.faces().size()) >= opt.max_faces) {
      res.stop_reason = "max-faces";
      ++step;
      break;
    }
    if (opt.progress && elapsed() - last_report > 0.5) {
      last_report = elapsed();
      GenerateProgress p{step + 1, int64_t(dec.faces().size()), int64_t(dec.stack_size()), components_started,
                         last_report, double(step + 1) / std::max(1e-9, last_report)};
      opt.progress(p);
    }
  }
  if (res.stop_reason.empty()) res.stop_reason = "max-steps";
  res.steps = step;
  res.mesh.F = dec.faces();
  res.seconds = elapsed();
  if (opt.progress) {
    opt.progress({res.steps, int64_t(res.mesh.F.size()), int64_t(dec.stack_size()), components_started, res.seconds,
                  double(res.steps) / std::max(1e-9, res.seconds)});
  }
  return res;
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
