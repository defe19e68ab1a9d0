// TreeMeshGPT modules: construction with the reference's key names, and one decoder layer
// path for the full forward (prefix mask), the KV-cache prefill and a decoding step.
#include "treemesh/nn/treemeshgpt.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include "treemesh/ckpt/int8_weights.hpp"
#include "treemesh/error.hpp"
#include "treemesh/kernels/gemv.hpp"

namespace treemesh {

// ---- small pieces -------------------------------------------------------------------

GammaNormImpl::GammaNormImpl(int64_t dim) {
  // unit offset: stored gamma starts at 0 and the norm multiplies by (gamma + 1)
  gamma = register_parameter("gamma", torch::zeros({dim}));
}

torch::Tensor GammaNormImpl::forward(const torch::Tensor& x) {
  auto xf = x.to(torch::kFloat);
  auto n = torch::layer_norm(xf, {xf.size(-1)}, {}, {}, 1e-5);
  return (n * (gamma.to(torch::kFloat) + 1.0)).to(x.scalar_type());
}

PointEmbedImpl::PointEmbedImpl(int64_t out_dim, DecodeStatePtr s) : state(std::move(s)) {
  std::vector<float> values = point_embed_basis();  // fixed, fp32 whatever the model's dtype
  basis = register_buffer("basis", torch::from_blob(values.data(), {3, kPointEmbedFeatures / 2}).clone());
  mlp = register_module("mlp", torch::nn::Linear(kPointEmbedFeatures + 3, out_dim));
}

torch::Tensor PointEmbedImpl::features(const torch::Tensor& xyz) {
  // sin/cos of projections up to ~400 rad: always fp32 (bf16 would lose whole radians), so
  // the training forward (bf16 autocast) sees the same features as generation (no autocast)
  c10::impl::ExcludeDispatchKeyGuard no_autocast(c10::autocast_dispatch_keyset);  // every device
  auto p = xyz.to(torch::kFloat);
  auto proj = torch::matmul(p, basis.to(torch::kFloat));
  return torch::cat({proj.sin(), proj.cos(), p}, -1);
}

torch::Tensor PointEmbedImpl::forward(const torch::Tensor& xyz) {
  auto feats = features(xyz);
  return linear_forward(*state, mlp, feats.to(mlp->weight.scalar_type()));
}

CrossAttentionFnImpl::CrossAttentionFnImpl(int64_t d, DecodeStatePtr s) : dim(d), state(std::move(s)) {
  to_q = register_module("to_q", torch::nn::Linear(torch::nn::LinearOptions(dim, dim).bias(false)));
  to_kv = register_module("to_kv", torch::nn::Linear(torch::nn::LinearOptions(dim, 2 * dim).bias(false)));
  to_out = register_module("to_out", torch::nn::Linear(dim, dim));
}

CrossAttentionBlockImpl::CrossAttentionBlockImpl(int64_t d, DecodeStatePtr s) {
  norm = register_module("norm", torch::nn::LayerNorm(torch::nn::LayerNormOptions({d})));
  norm_context = register_module("norm_context", torch::nn::LayerNorm(torch::nn::LayerNormOptions({d})));
  fn = register_module("fn", CrossAttentionFn(d, std::move(s)));
}

static torch::Tensor layer_norm_fp32(torch::nn::LayerNorm& ln, const torch::Tensor& x) {
  auto y = torch::layer_norm(x.to(torch::kFloat), {x.size(-1)}, ln->weight.to(torch::kFloat),
                             ln->bias.to(torch::kFloat), 1e-5);
  return y.to(ln->weight.scalar_type());
}

torch::Tensor CrossAttentionFnImpl::forward(const torch::Tensor& queries, const torch::Tensor& context) {
  auto q = linear_forward(*state, to_q, queries);  // [B, M, C]
  auto kv = linear_forward(*state, to_kv, context).chunk(2, -1);
  auto scores = matmul_bf16(*state, q, kv[0].transpose(-1, -2)).to(torch::kFloat) * (1.0 / std::sqrt(double(dim)));
  auto attn = torch::softmax(scores, -1).to(q.scalar_type());  // [B, M, N]
  return linear_forward(*state, to_out, matmul_bf16(*state, attn, kv[1]));
}

torch::Tensor CrossAttentionBlockImpl::forward(const torch::Tensor& queries, const torch::Tensor& context) {
  return fn->forward(layer_norm_fp32(norm, queries), layer_norm_fp32(norm_context, context));
}

GegluNetImpl::GegluNetImpl(int64_t dim, int64_t inner, DecodeStatePtr s) : state(std::move(s)) {
  in = register_module("0", torch::nn::Linear(dim, 2 * inner));
  out = register_module("2", torch::nn::Linear(inner, dim));
}

FeedForwardBlockImpl::FeedForwardBlockImpl(int64_t dim, DecodeStatePtr s) {
  norm = register_module("norm", torch::nn::LayerNorm(torch::nn::LayerNormOptions({dim})));
  fn = register_module("fn", GegluFn(dim, std::move(s)));
}

// value * gelu(gate) with the first half of the projection the value (exact erf gelu). The
// gate is made contiguous first: LibTorch 1.13's gelu and its backward on the strided half
// take the scalar path, 8x slower (measured 6.8 vs 0.8 ms on [962, 1024] bf16).
static torch::Tensor glu_gelu(const torch::Tensor& projected) {
  auto parts = projected.chunk(2, -1);
  return parts[0] * torch::gelu(parts[1].contiguous());
}

torch::Tensor GegluNetImpl::forward(const torch::Tensor& x) {
  return linear_forward(*state, out, glu_gelu(linear_forward(*state, in, x)));
}

torch::Tensor FeedForwardBlockImpl::forward(const torch::Tensor& x) { return fn->forward(layer_norm_fp32(norm, x)); }

ToLatentImpl::ToLatentImpl(int64_t dim, int64_t latent_dim, DecodeStatePtr s) : state(std::move(s)) {
  norm = register_module("0", torch::nn::LayerNorm(torch::nn::LayerNormOptions({dim})));
  proj = register_module("1", torch::nn::Linear(dim, latent_dim));
}

torch::Tensor ToLatentImpl::forward(const torch::Tensor& x) { return linear_forward(*state, proj, layer_norm_fp32(norm, x)); }

CloudEncoderImpl::CloudEncoderImpl(const ModelConfig& c, DecodeStatePtr s) {
  point_embed = register_module("point_embed", PointEmbed(c.point_width, s));
  Q = register_parameter("Q", torch::randn({c.latent_queries, c.point_width}));
  auto blocks = torch::nn::ModuleList();
  cross_attn = CrossAttentionBlock(c.point_width, s);
  cross_ff = FeedForwardBlock(c.point_width, s);
  blocks->push_back(cross_attn);
  blocks->push_back(cross_ff);
  register_module("cross_attend_blocks", blocks);
  to_latent = register_module("to_latent", ToLatent(c.point_width, c.latent_dim, std::move(s)));
}

torch::Tensor CloudEncoderImpl::forward(const torch::Tensor& points) {
  auto ctx = point_embed->forward(points);                       // [B, N, C]
  auto q = Q.unsqueeze(0).expand({points.size(0), -1, -1});      // [B, M, C]
  auto x = cross_attn->forward(q, ctx) + q;
  x = cross_ff->forward(x) + x;
  return to_latent->forward(x);
}

SelfAttentionImpl::SelfAttentionImpl(int64_t dim, int64_t h, int64_t hd, DecodeStatePtr s)
    : heads(h), head_dim(hd), state(std::move(s)) {
  auto lin = [](int64_t i, int64_t o) { return torch::nn::Linear(torch::nn::LinearOptions(i, o).bias(false)); };
  to_q = register_module("to_q", lin(dim, h * hd));
  to_k = register_module("to_k", lin(dim, h * hd));
  to_v = register_module("to_v", lin(dim, h * hd));
  to_out = register_module("to_out", lin(h * hd, dim));
}

namespace {
// [B, T, H*h] -> [B, H, T, h]
torch::Tensor split_heads(const torch::Tensor& t, int64_t heads) {
  return t.view({t.size(0), t.size(1), heads, -1}).transpose(1, 2);
}
// [B, H, T, h] -> [B, T, H*h]
torch::Tensor merge_heads(const torch::Tensor& t) { return t.transpose(1, 2).reshape({t.size(0), t.size(2), -1}); }

// One query per sequence over its cache slots of a layer with the single-query kernels: q
// [B, 1, H*h], batch row b = cache sequence seq[b] over slots [0, lens[b]) -> [B, 1, H*h]
// fp32. [O(H h sum(lens))]
torch::Tensor attend_cached_rows(const DecodeState& s, const KVCache& cache, size_t layer, const torch::Tensor& q,
                                 const std::vector<int64_t>& seq, const std::vector<int64_t>& lens) {
  const torch::Tensor &K = cache.k[layer], &V = cache.v[layer];
  const int64_t heads = K.size(1), width = K.size(3), B = q.size(0);
  const int64_t stride = *std::max_element(lens.begin(), lens.end());
  auto qf = q.to(torch::kFloat).contiguous();
  auto out = torch::empty({B, 1, heads * width}, qf.options());
  auto scratch = torch::empty({B * heads * stride}, qf.options());
  const AttendCache src{K.data_ptr(), V.data_ptr(), K.scalar_type() == torch::kBFloat16, K.size(2),
                        cache.shared_prefix, cache.tail_stride()};
  attend_cached(src, seq.data(), lens.data(), B, qf.data_ptr<float>(), out.data_ptr<float>(),
                scratch.data_ptr<float>(), heads, stride, width, float(1.0 / std::sqrt(double(width))),
                kernel_splitter(s, 2 * B * heads * stride * width * int64_t(K.element_size()), 1));
  return out;
}

// Sequence b's slots [0, len) of a cache tensor [1, H, rows, h] as [1, H, len, h]: a view for
// one sequence (or the first), else its prefix and steps joined. [O(1) or O(len)]
torch::Tensor sequence_rows(const KVCache& cache, const torch::Tensor& t, int64_t b, int64_t len) {
  const int64_t P = std::min(cache.shared_prefix, len);
  if (b == 0 || len <= P) return t.narrow(2, 0, len);
  return torch::cat({t.narrow(2, 0, P), t.narrow(2, cache.row(b, P), len - P)}, 2);
}

// blocked(i, j) for the T positions at slots [start, start + T) against slots [0, start + T):
// not (j <= start + i or j < prefix_len). Prefix rows see the prefix only, sequence rows the
// prefix and the past. Undefined for one position (the newest sees every slot). [O(T (start + T))]
torch::Tensor blocked_mask(int64_t start, int64_t T, int64_t prefix_len, torch::Device device) {
  if (T == 1) return {};
  auto opt = torch::TensorOptions().dtype(torch::kLong).device(device);
  auto rows = torch::arange(start, start + T, opt).unsqueeze(1), cols = torch::arange(start + T, opt).unsqueeze(0);
  return ((cols <= rows) | (cols < prefix_len)).logical_not();
}
}  // namespace

namespace {
// Softmax attention of q [B, H, T, h] over keys/values [B, H, len, h] with blocked [T, len]
// (true: masked) or undefined. fp32 arithmetic: CPU bf16 batched matmul is a slow reference
// kernel in LibTorch 1.13. A single query over a GPU cache stays at the cache's width (the
// bytes it reads each step). -> [B, H, T, h]. [O(B H T len h)]
torch::Tensor attend_over(const torch::Tensor& q, const torch::Tensor& keys, const torch::Tensor& values,
                          const torch::Tensor& blocked, bool one_cached_query, double scale) {
  const auto compute = one_cached_query && !q.device().is_cpu() ? keys.scalar_type() : torch::kFloat;
  auto scores = torch::matmul(q.to(compute), keys.to(compute).transpose(-1, -2)) * scale;
  if (blocked.defined()) scores.masked_fill_(blocked, -std::numeric_limits<float>::infinity());
  auto attn = torch::softmax(scores.to(torch::kFloat), -1).to(compute);
  return torch::matmul(attn, values.to(compute));
}

// Many positions over a bf16 cache on the CPU (the prefill: 2048 latents over each other)
// in blocks of query rows: scores and weighted sums as 2-D bf16 matmuls per head through
// oneDNN (LibTorch 1.13's CPU bf16 batched matmul is a slow reference loop, and fp32 goes
// through OpenBLAS at a fraction of the bf16 rate), the softmax in fp32 in one pass
// (softmax_rows_bf16); a block's scores stay in cache. q [1, H, T, h], keys/values [1, H, len, h], blocked [T, len] or undefined.
// -> [1, H, T, h] bf16. [O(H T len h)]
torch::Tensor attend_rows_bf16(const DecodeState& s, const torch::Tensor& q, const torch::Tensor& keys,
                               const torch::Tensor& values, const torch::Tensor& blocked, double scale) {
  constexpr int64_t kRows = 256;
  const int64_t H = q.size(1), T = q.size(2);
  auto out = torch::empty_like(q);
  auto qs = (q * scale).to(torch::kBFloat16);
  for (int64_t hh = 0; hh < H; ++hh) {
    auto kt = keys[0][hh].t(), v = values[0][hh];
    for (int64_t r = 0; r < T; r += kRows) {
      const int64_t n = std::min(kRows, T - r);
      auto scores = torch::mm(qs[0][hh].narrow(0, r, n), kt).contiguous();  // [n, len] bf16
      if (blocked.defined()) scores.masked_fill_(blocked.narrow(0, r, n), -std::numeric_limits<float>::infinity());
      auto* p = reinterpret_cast<uint16_t*>(scores.data_ptr());
      softmax_rows_bf16(p, p, n, scores.size(1), kernel_splitter(s, 2 * n * scores.size(1), 1));
      out[0][hh].narrow(0, r, n).copy_(torch::mm(scores, v));
    }
  }
  return out;
}
}  // namespace

// Prefix rows over the prefix, sequence rows over the prefix and causally over the sequence:
// the (prefix x sequence) block a full square would compute and mask is never formed. The
// matmuls run in the projections' dtype (bf16 under training's autocast, which would cast
// fp32 operands back anyway), the softmax in fp32 as in generation.
torch::Tensor SelfAttentionImpl::forward_split(const torch::Tensor& x, int64_t P, const torch::Tensor& seq_bias) {
  const int64_t T = x.size(1);
  auto qkv = decode_linears(*state, {&to_q, &to_k, &to_v}, x);
  auto q = split_heads(qkv[0] * (1.0 / std::sqrt(double(head_dim))), heads);  // [B, H, T, h]
  auto k = split_heads(qkv[1], heads), v = split_heads(qkv[2], heads);
  const DecodeState& s = *state;
  auto attend = [&s](const torch::Tensor& q_rows, const torch::Tensor& keys, const torch::Tensor& values,
                   const torch::Tensor& bias) {
    auto scores = matmul_bf16(s, q_rows, keys.transpose(-1, -2)).to(torch::kFloat);
    if (bias.defined()) scores.add_(bias);  // 5x faster than a broadcast masked_fill_
    return matmul_bf16(s, torch::softmax(scores, -1).to(values.scalar_type()), values);
  };
  auto kp = k.narrow(2, 0, P), vp = v.narrow(2, 0, P);
  auto out_prefix = attend(q.narrow(2, 0, P), kp, vp, {});
  auto out_seq = attend(q.narrow(2, P, T - P), k, v, seq_bias);
  return decode_linear(s, to_out, merge_heads(torch::cat({out_prefix, out_seq}, 2)).to(x.scalar_type()));
}

void SelfAttentionImpl::write_cache(const torch::Tensor& x, const CacheSlots& at) {
  auto kv = decode_linears(*state, {&to_k, &to_v}, x);
  auto keys = split_heads(kv[0], heads), values = split_heads(kv[1], heads);
  KVCache& cache = *at.cache;
  cache.k[at.layer].narrow(2, at.start, x.size(1)).copy_(keys[0]);
  cache.v[at.layer].narrow(2, at.start, x.size(1)).copy_(values[0]);
}

torch::Tensor SelfAttentionImpl::forward(const torch::Tensor& x, const torch::Tensor& blocked, const CacheSlots& at) {
  const int64_t T = x.size(1), B = x.size(0);
  const double scale = 1.0 / std::sqrt(double(head_dim));
  const DecodeState& s = *state;
  auto qkv = decode_linears(s, {&to_q, &to_k, &to_v}, x);  // a few positions: one parallel region
  auto q = split_heads(qkv[0], heads);                  // [B, H, T, h]
  auto keys = split_heads(qkv[1], heads), values = split_heads(qkv[2], heads);
  if (!at.cache)
    return decode_linear(s, to_out, merge_heads(attend_over(q, keys, values, blocked, false, scale)).to(x.scalar_type()));
  KVCache& cache = *at.cache;
  auto& K = cache.k[at.layer];
  auto& V = cache.v[at.layer];
  // each batch row's sequence and slot count after this call
  std::vector<int64_t> seq(size_t(B), 0), lens(size_t(B), at.start + T);
  for (int64_t b = 0; b < B; ++b) {
    if (at.rows) seq[b] = at.rows->sequence[b], lens[b] = at.rows->slot[b] + 1;
    K.narrow(2, cache.row(seq[b], lens[b] - T), T).copy_(keys[b]);
    V.narrow(2, cache.row(seq[b], lens[b] - T), T).copy_(values[b]);
  }
  if (T == 1 && s.options.fast_gemv && x.device().is_cpu() && gemv_available_fp32())  // straight over the cache rows
    return decode_linear(s, to_out, attend_cached_rows(s, cache, at.layer, qkv[0], seq, lens).to(x.scalar_type()));
  if (T > 1 && B == 1 && s.options.fast_prefix && x.device().is_cpu() && K.scalar_type() == torch::kBFloat16 &&
      !s.options.bf16_widened())
    return decode_linear(s, to_out, merge_heads(attend_rows_bf16(s, q, sequence_rows(cache, K, 0, lens[0]),
                                                              sequence_rows(cache, V, 0, lens[0]), blocked, scale)));
  std::vector<torch::Tensor> out;  // one sequence at a time over its own slots
  for (int64_t b = 0; b < B; ++b)
    out.push_back(attend_over(q.narrow(0, b, 1), sequence_rows(cache, K, seq[b], lens[b]),
                              sequence_rows(cache, V, seq[b], lens[b]), blocked, T == 1, scale));
  return decode_linear(s, to_out, merge_heads(B == 1 ? out[0] : torch::cat(out, 0)).to(x.scalar_type()));
}

GluFeedForwardImpl::GluFeedForwardImpl(int64_t dim, DecodeStatePtr s) : state(s) {
  glu = register_module("0", Glu(dim, 4 * dim, std::move(s)));
  out = register_module("2", torch::nn::Linear(4 * dim, dim));
}

torch::Tensor GluImpl::forward(const torch::Tensor& x) { return glu_gelu(decode_linear(*state, proj, x)); }

torch::Tensor GluFeedForwardImpl::forward(const torch::Tensor& x) { return decode_linear(*state, out, glu->forward(x)); }

AttentionLayerImpl::AttentionLayerImpl(int64_t dim, int64_t heads, int64_t head_dim, DecodeStatePtr s) {
  norms = register_module("0", NormSlot(dim));
  attn = register_module("1", SelfAttention(dim, heads, head_dim, std::move(s)));
}

torch::Tensor AttentionLayerImpl::forward(const torch::Tensor& x, const torch::Tensor& blocked, const CacheSlots& at) {
  return attn->forward(norms->forward(x), blocked, at);
}

torch::Tensor AttentionLayerImpl::forward_split(const torch::Tensor& x, int64_t prefix_len, const torch::Tensor& seq_bias) {
  return attn->forward_split(norms->forward(x), prefix_len, seq_bias);
}

FeedForwardLayerImpl::FeedForwardLayerImpl(int64_t dim, DecodeStatePtr s) {
  norms = register_module("0", NormSlot(dim));
  fn = register_module("1", FeedForwardFn(dim, std::move(s)));
}

torch::Tensor FeedForwardLayerImpl::forward(const torch::Tensor& x) { return fn->forward(norms->forward(x)); }

// ---- decoder ------------------------------------------------------------------------

DecoderImpl::DecoderImpl(const ModelConfig& c, DecodeStatePtr s) {
  layers = register_module("layers", torch::nn::ModuleList());
  for (int64_t i = 0; i < c.depth; ++i) {
    attn_layers.push_back(AttentionLayer(c.width, c.heads, c.head_dim, s));
    ff_layers.push_back(FeedForwardLayer(c.width, s));
    layers->push_back(attn_layers.back());
    layers->push_back(ff_layers.back());
  }
  final_norm = register_module("final_norm", GammaNorm(c.width));
}

torch::Tensor DecoderImpl::run_layers(torch::Tensor x, const torch::Tensor& blocked, KVCache* cache, int64_t start,
                                      int64_t split_prefix, const DecodeRows* rows, bool need_output) {
  for (size_t l = 0; l < attn_layers.size(); ++l) {
    if (!need_output && l + 1 == attn_layers.size()) {  // only the last layer's keys and values are read later
      attn_layers[l]->attn->write_cache(attn_layers[l]->norms->forward(x), {cache, l, start, rows});
      return {};
    }
    x = x + (split_prefix > 0 ? attn_layers[l]->forward_split(x, split_prefix, blocked)
                              : attn_layers[l]->forward(x, blocked, {cache, l, start, rows}));
    x = x + ff_layers[l]->forward(x);
  }
  return final_norm->forward(x);
}

torch::Tensor DecoderImpl::forward(const torch::Tensor& x, int64_t prefix_len) {
  if (prefix_len <= 0 || prefix_len >= x.size(1)) return forward_full_mask(x, prefix_len);
  // sequence rows [N, P + N]: -inf where a column is a later sequence position, else 0
  const int64_t N = x.size(1) - prefix_len;
  auto opt = torch::TensorOptions().dtype(torch::kLong).device(x.device());
  auto rows = torch::arange(N, opt).unsqueeze(1), cols = torch::arange(prefix_len + N, opt).unsqueeze(0);
  auto bias = torch::zeros({N, prefix_len + N}, torch::TensorOptions().dtype(torch::kFloat).device(x.device()));
  bias.masked_fill_((cols - prefix_len) > rows, -std::numeric_limits<float>::infinity());
  return run_layers(x, bias, nullptr, 0, prefix_len);
}

torch::Tensor DecoderImpl::forward_full_mask(const torch::Tensor& x, int64_t prefix_len) {
  return run_layers(x, blocked_mask(0, x.size(1), prefix_len, x.device()), nullptr, 0);
}

void DecoderImpl::prefill(KVCache& cache, const torch::Tensor& prefix) {
  const int64_t P = prefix.size(1);
  if (prefix.size(0) != 1) fail("KV cache prefill: batch must be 1, got {}", prefix.size(0));
  if (P > cache.capacity) fail("KV cache prefill: prefix {} exceeds capacity {}", P, cache.capacity);
  if (cache.batch > 1 && P > cache.shared_prefix)
    fail("KV cache prefill: prefix {} is more than the {} slots the batch shares", P, cache.shared_prefix);
  cache.prefix_len = P;
  // every prefix position sees the whole prefix (no mask), and nothing reads the outputs
  run_layers(prefix, {}, &cache, 0, 0, nullptr, /*need_output=*/false);
  cache.length = P;
}

torch::Tensor DecoderImpl::step(KVCache& cache, const torch::Tensor& x, int64_t slot) {
  const int64_t T = x.size(1);
  if (x.size(0) != 1) fail("KV cache step: batch must be 1, got {}", x.size(0));
  if (slot < cache.prefix_len || slot + T > cache.capacity)
    fail("KV cache step: slots [{}, {}) outside [{}, {})", slot, slot + T, cache.prefix_len, cache.capacity);
  if (slot > cache.length)
    fail("KV cache step: slot {} skips unwritten slots (cache holds {})", slot, cache.length);
  auto h = run_layers(x, blocked_mask(slot, T, cache.prefix_len, x.device()), &cache, slot);
  cache.length = slot + T;
  return h;
}

torch::Tensor DecoderImpl::step_rows(KVCache& cache, const torch::Tensor& x, const DecodeRows& rows) {
  const int64_t B = x.size(0);
  if (x.size(1) != 1 || int64_t(rows.sequence.size()) != B || int64_t(rows.slot.size()) != B)
    fail("KV cache step: {} sequences and {} slots for a batch of {} x {} positions", rows.sequence.size(),
         rows.slot.size(), B, x.size(1));
  for (int64_t b = 0; b < B; ++b) {
    if (rows.sequence[b] < 0 || rows.sequence[b] >= cache.batch)
      fail("KV cache step: sequence {} outside the cache's {}", rows.sequence[b], cache.batch);
    if (rows.slot[b] < cache.prefix_len || rows.slot[b] >= cache.capacity)
      fail("KV cache step: slot {} outside [{}, {})", rows.slot[b], cache.prefix_len, cache.capacity);
  }
  return run_layers(x, {}, &cache, 0, 0, &rows);
}

// ---- whole model --------------------------------------------------------------------

static torch::nn::Sequential make_head(int64_t in, int64_t dim, int64_t out) {
  return torch::nn::Sequential(torch::nn::Linear(in, dim), torch::nn::ReLU(), torch::nn::Linear(dim, dim),
                               torch::nn::ReLU(), torch::nn::Linear(dim, out));
}

TreeMeshGPTImpl::TreeMeshGPTImpl(const ModelConfig& c) : config_(c), state_(std::make_shared<DecodeState>()) {
  c.validate();
  const int64_t D = c.width, C = c.point_width, Q = c.num_classes();
  sos_emb = register_parameter("sos_emb", torch::randn({D}));
  fc_edges = register_module("fc_edges", torch::nn::Linear(2 * C, D));
  sos_emb_2 = register_parameter("sos_emb_2", torch::randn({C}));
  fc_edges_2 = register_module("fc_edges_2", torch::nn::Linear(2 * C, D));
  decoder = register_module("decoder", Decoder(c, state_));
  head_coord1 = register_module("head_coord1", make_head(D, D, Q + 2));
  coord1_emb = register_module("coord1_emb", torch::nn::Embedding(Q, D));
  head_coord2 = register_module("head_coord2", make_head(2 * D, D, Q));
  coord2_emb = register_module("coord2_emb", torch::nn::Embedding(Q, D));
  head_coord3 = register_module("head_coord3", make_head(3 * D, D, Q));
  pc_encoder = register_module("pc_encoder", CloudEncoder(c, state_));
  pc_adapter = register_module("pc_adapter", torch::nn::Linear(c.latent_dim, D));
}

torch::Tensor TreeMeshGPTImpl::encode_points(const torch::Tensor& points) {
  return pc_encoder->forward(points.to(sos_emb.device()));
}

torch::Tensor TreeMeshGPTImpl::prefix_from_latents(const torch::Tensor& latents) {
  return linear_forward(*state_, pc_adapter, latents.to(pc_adapter->weight.scalar_type()));
}

torch::Tensor dequantize_tensor(const torch::Tensor& q, int bits) {
  const double range = double((int64_t{1} << bits) - 1);
  return q.to(torch::kFloat) * (1.0 / range) - 0.5;
}

torch::Tensor TreeMeshGPTImpl::positional_encoding(const torch::Tensor& positions) const {
  const int64_t D = config_.width;
  auto fopt = torch::TensorOptions().dtype(torch::kFloat).device(positions.device());
  auto div = torch::exp(torch::arange(0, D, 2, fopt) * (-std::log(10000.0) / double(D)));
  auto arg = positions.to(torch::kFloat).unsqueeze(1) * div.unsqueeze(0);  // [N, D/2]
  return torch::stack({arg.sin(), arg.cos()}, -1).reshape({positions.size(0), D});
}

torch::Tensor TreeMeshGPTImpl::embed_inputs(const torch::Tensor& kind, const torch::Tensor& u_q,
                                            const torch::Tensor& v_q, const torch::Tensor& positions) {
  const int bits = config_.quant_bits;
  auto dev = sos_emb.device();
  auto k = kind.to(dev);
  auto eu = pc_encoder->point_embed->forward(dequantize_tensor(u_q.to(dev), bits));  // [B, N, C]
  auto ev = pc_encoder->point_embed->forward(dequantize_tensor(v_q.to(dev), bits));
  // a few positions (decoding) go through the GEMV kernels, row by row the same for any batch
  auto edge = decode_linear(*state_, fc_edges, torch::cat({eu, ev}, -1)).to(torch::kFloat);
  auto sos2_in = torch::cat({eu, sos_emb_2.expand_as(eu)}, -1);
  auto sos2 = decode_linear(*state_, fc_edges_2, sos2_in).to(torch::kFloat);
  auto sos = sos_emb.to(torch::kFloat).expand_as(edge);
  auto ku = k.unsqueeze(-1);
  auto emb = torch::where(ku == int64_t(InputKind::Sos), sos,
                          torch::where(ku == int64_t(InputKind::Sos2), sos2, edge));
  emb = emb + positional_encoding(positions.to(dev)).unsqueeze(0);
  return emb.to(sos_emb.scalar_type());
}

// Linear / ReLU / Linear / ReLU / Linear; a few positions go through the decode GEMVs
// (LibTorch's batch-1 bf16 linear is several times slower), more through LibTorch's GEMM
// (widened where bf16 is slow), training through forward().
static torch::Tensor run_head(const DecodeState& s, torch::nn::Sequential& head, const torch::Tensor& x) {
  if (torch::GradMode::is_enabled()) return head->forward(x);
  auto h = x.contiguous();
  for (auto& m : head->children()) {
    if (auto impl = std::dynamic_pointer_cast<torch::nn::LinearImpl>(m)) {
      torch::nn::Linear l(impl);
      h = decode_linear(s, l, h);
    } else if (m->as<torch::nn::ReLU>()) {
      h = torch::relu(h);
    } else {
      return head->forward(x);  // not the reference head layout: no shortcut
    }
  }
  return h;
}

torch::Tensor TreeMeshGPTImpl::logits_z(const torch::Tensor& h) { return run_head(*state_, head_coord1, h); }

torch::Tensor TreeMeshGPTImpl::logits_y(const torch::Tensor& h, const torch::Tensor& z) {
  return run_head(*state_, head_coord2, torch::cat({h, coord1_emb->forward(z)}, -1));
}

torch::Tensor TreeMeshGPTImpl::logits_x(const torch::Tensor& h, const torch::Tensor& z, const torch::Tensor& y) {
  return run_head(*state_, head_coord3, torch::cat({h, coord1_emb->forward(z), coord2_emb->forward(y)}, -1));
}

void TreeMeshGPTImpl::to_dtype(torch::Dtype dtype) {
  auto& basis = pc_encoder->point_embed->basis;
  const torch::Device device = basis.device();
  to(dtype);  // casts every buffer too: a round trip through bf16 would move pi * 2^7 by 0.12
  std::vector<float> exact = point_embed_basis();
  basis.set_data(torch::from_blob(exact.data(), {3, kPointEmbedFeatures / 2}).clone().to(device));
}

std::vector<std::pair<std::string, torch::Tensor>> model_state(TreeMeshGPTImpl& m) {
  std::vector<std::pair<std::string, torch::Tensor>> out;
  for (auto& p : m.named_parameters(true)) out.emplace_back(p.key(), p.value());
  for (auto& b : m.named_buffers(true)) out.emplace_back(b.key(), b.value());
  return out;
}

int64_t quantize_for_decoding(TreeMeshGPTImpl& m) {
  if (m.dtype_probe().scalar_type() != torch::kBFloat16 || !m.dtype_probe().device().is_cpu())
    fail("int8 decoding: the model must be bf16 on the CPU");
  torch::NoGradGuard ng;
  DecodeState& state = m.decode_state();
  int64_t bytes = 0;
  for (auto& p : m.named_parameters(true)) {
    auto& W = p.value();
    if (!int8_quantizable(p.key(), W.sizes().vec())) continue;
    const int64_t out = W.size(0), in = W.size(1);
    bytes += out * in + out * 4;
    if (state.has_int8(W)) continue;  // done already (or loaded from an int8 file)
    auto Wc = W.contiguous();
    auto Wq = torch::empty({out, in}, torch::kInt8), scale = torch::empty({out}, torch::kFloat);
    auto deq = torch::empty({out, in}, torch::kBFloat16);
    const auto* w16 = reinterpret_cast<const uint16_t*>(Wc.data_ptr());
    int8_t* q = Wq.data_ptr<int8_t>();
    float* sc = scale.data_ptr<float>();
    auto* d16 = reinterpret_cast<uint16_t*>(deq.data_ptr());
    at::parallel_for(0, out, 64, [&](int64_t r0, int64_t r1) {  // rows are independent
      quantize_rows_int8(w16 + r0 * in, r1 - r0, in, q + r0 * in, sc + r0);
      // every other path (the prefill's GEMMs, scoring) runs the same quantized weights
      dequantize_rows_int8(q + r0 * in, sc + r0, r1 - r0, in, DType::BFloat16, d16 + r0 * in);
    });
    W.copy_(deq);
    state.use_int8(W, Wq, scale);
  }
  return bytes;
}

}  // namespace treemesh
