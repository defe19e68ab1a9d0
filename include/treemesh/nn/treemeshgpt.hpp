#pragma once
// The TreeMeshGPT network in LibTorch (spec section 4): point-cloud encoder, Transformer
// decoder with a prefix-full / sequence-causal mask, hierarchical z -> y -> x heads.
// Module and parameter names reproduce the reference state-dict keys exactly, so that
// named_parameters() plus named_buffers() list the 291 keys of treemeshgpt_7bit.pt.
//
// Shapes: B batch, P prefix length (latent queries M), N sequence length, D width,
// C point width, H heads, h head width, Q = 2^quant_bits.
//
// Every module that runs a linear holds its model's DecodeState (decode_state.hpp): the
// options and int8 weights of the CPU decode path. A module built alone gets a state of its
// own (the default argument); TreeMeshGPTImpl gives all of its modules one.
#include <torch/torch.h>

#include "treemesh/nn/decode_state.hpp"
#include "treemesh/nn/kv_cache.hpp"
#include "treemesh/model/model_config.hpp"

namespace treemesh {

// LayerNorm without affine terms, eps 1e-5, times (gamma + 1). Key: "gamma" [D].
// Computed in fp32 whatever the input dtype (bf16 inference keeps norm statistics exact).
class GammaNormImpl : public torch::nn::Module {
 public:
  explicit GammaNormImpl(int64_t dim);
  torch::Tensor forward(const torch::Tensor& x);  // [..., D] -> [..., D], x's dtype
  torch::Tensor gamma;
};
TORCH_MODULE(GammaNorm);

// A module holding one child under the name "0" (x-transformers' norms ModuleList slot).
class NormSlotImpl : public torch::nn::Module {
 public:
  explicit NormSlotImpl(int64_t dim) : norm(register_module("0", GammaNorm(dim))) {}
  torch::Tensor forward(const torch::Tensor& x) { return norm->forward(x); }  // [..., D] -> [..., D]
  GammaNorm norm;
};
TORCH_MODULE(NormSlot);

// PointEmbed: basis [3, 24] buffer, mlp Linear(51 -> C).
class PointEmbedImpl : public torch::nn::Module {
 public:
  explicit PointEmbedImpl(int64_t out_dim, DecodeStatePtr s = std::make_shared<DecodeState>());
  torch::Tensor forward(const torch::Tensor& xyz);  // [..., 3] float -> [..., C]
  // [sin(proj), cos(proj), xyz] [..., 51] in fp32 with proj = xyz @ basis, also under bf16
  // autocast (which would run the matmul in bf16: 0.4 rad off at 201 rad). [O(n)]
  torch::Tensor features(const torch::Tensor& xyz);
  torch::Tensor basis;
  torch::nn::Linear mlp{nullptr};
  DecodeStatePtr state;
};
TORCH_MODULE(PointEmbed);

// The encoder's cross-attention block (keys norm, norm_context, fn.{to_q,to_kv,to_out}).
class CrossAttentionFnImpl : public torch::nn::Module {
 public:
  explicit CrossAttentionFnImpl(int64_t dim, DecodeStatePtr s = std::make_shared<DecodeState>());
  // One head of width C: normed queries [B, M, C], normed context [B, N, C] -> [B, M, C].
  // [O(B M N C + (M + N) C^2)]
  torch::Tensor forward(const torch::Tensor& queries, const torch::Tensor& context);
  torch::nn::Linear to_q{nullptr}, to_kv{nullptr}, to_out{nullptr};
  int64_t dim;
  DecodeStatePtr state;
};
TORCH_MODULE(CrossAttentionFn);

class CrossAttentionBlockImpl : public torch::nn::Module {
 public:
  explicit CrossAttentionBlockImpl(int64_t dim, DecodeStatePtr s = std::make_shared<DecodeState>());
  // queries [B, M, C], context [B, N, C] -> [B, M, C] (attention output, no residual)
  torch::Tensor forward(const torch::Tensor& queries, const torch::Tensor& context);
  torch::nn::LayerNorm norm{nullptr}, norm_context{nullptr};
  CrossAttentionFn fn{nullptr};
};
TORCH_MODULE(CrossAttentionBlock);

// GEGLU feed-forward with keys net.0 (C -> 8C) and net.2 (4C -> C).
class GegluNetImpl : public torch::nn::Module {
 public:
  GegluNetImpl(int64_t dim, int64_t inner, DecodeStatePtr s = std::make_shared<DecodeState>());
  torch::Tensor forward(const torch::Tensor& x);  // [.., C] -> [.., C]
  torch::nn::Linear in{nullptr}, out{nullptr};
  DecodeStatePtr state;
};
TORCH_MODULE(GegluNet);

class GegluFnImpl : public torch::nn::Module {
 public:
  explicit GegluFnImpl(int64_t dim, DecodeStatePtr s = std::make_shared<DecodeState>())
      : net(register_module("net", GegluNet(dim, 4 * dim, std::move(s)))) {}
  torch::Tensor forward(const torch::Tensor& x) { return net->forward(x); }
  GegluNet net;
};
TORCH_MODULE(GegluFn);

class FeedForwardBlockImpl : public torch::nn::Module {
 public:
  explicit FeedForwardBlockImpl(int64_t dim, DecodeStatePtr s = std::make_shared<DecodeState>());
  torch::Tensor forward(const torch::Tensor& x);  // [.., C] -> [.., C] (no residual)
  torch::nn::LayerNorm norm{nullptr};
  GegluFn fn{nullptr};
};
TORCH_MODULE(FeedForwardBlock);

// to_latent: "0" LayerNorm(C), "1" Linear(C -> latent_dim).
class ToLatentImpl : public torch::nn::Module {
 public:
  ToLatentImpl(int64_t dim, int64_t latent_dim, DecodeStatePtr s = std::make_shared<DecodeState>());
  torch::Tensor forward(const torch::Tensor& x);  // [.., C] -> [.., latent_dim]
  torch::nn::LayerNorm norm{nullptr};
  torch::nn::Linear proj{nullptr};
  DecodeStatePtr state;
};
TORCH_MODULE(ToLatent);

class CloudEncoderImpl : public torch::nn::Module {
 public:
  explicit CloudEncoderImpl(const ModelConfig& c, DecodeStatePtr s = std::make_shared<DecodeState>());
  // points [B, N, 3] in [-0.5, 0.5] -> latents [B, M, latent_dim]. [O(B M N C)]
  torch::Tensor forward(const torch::Tensor& points);
  PointEmbed point_embed{nullptr};
  torch::Tensor Q;  // [M, C] learned queries
  CrossAttentionBlock cross_attn{nullptr};
  FeedForwardBlock cross_ff{nullptr};
  ToLatent to_latent{nullptr};
};
TORCH_MODULE(CloudEncoder);

// Where one call of a decoder attention layer keeps its keys and values: layer `layer` of a
// KV cache, the call's T positions at slots [start, start + T) and attending to slots
// [0, start + T); or no cache (the full forward: the keys and values are the call's own).
// rows: for a batch of B sequences sharing the cache's prefix (T = 1), batch row b is cache
// sequence rows->sequence[b] at slot rows->slot[b] (start unused); null: one sequence,
// number 0, at `start`.
struct DecodeRows {
  std::vector<int64_t> sequence, slot;
};
struct CacheSlots {
  KVCache* cache = nullptr;
  size_t layer = 0;
  int64_t start = 0;
  const DecodeRows* rows = nullptr;
};

// Decoder self-attention (keys to_q, to_k, to_v, to_out; no biases).
class SelfAttentionImpl : public torch::nn::Module {
 public:
  SelfAttentionImpl(int64_t dim, int64_t heads, int64_t head_dim, DecodeStatePtr s = std::make_shared<DecodeState>());
  // Normed x [B, T, D] -> [B, T, D] (no residual). blocked [T, keys] true where a position
  // may not attend, or undefined (everything visible). With a cache (B = 1, or B sequences
  // of one position each) the call's keys and values are written to its slots first and
  // attention runs over the cache; one position per sequence on the CPU goes through the
  // GEMV and single-query kernels (gemv.hpp).
  // [O(B T (D^2 + keys D))]
  torch::Tensor forward(const torch::Tensor& x, const torch::Tensor& blocked, const CacheSlots& at = {});
  // The full forward's attention without forming the masked (prefix x sequence) block:
  // normed x [B, P + N, D], seq_bias [N, P + N] fp32, -inf where sequence row n may not
  // attend (a later sequence position) and 0 elsewhere -> [B, P + N, D], equal to forward()
  // with the prefix mask. [O(B (P + N) D^2 + B (P^2 + N (P + N)) D)]
  torch::Tensor forward_split(const torch::Tensor& x, int64_t prefix_len, const torch::Tensor& seq_bias);
  // Only the keys and values of normed x [1, T, D] into the cache slots [at.start, +T) of
  // sequence 0 (the prefill's last layer, whose outputs nothing reads). [O(T D^2)]
  void write_cache(const torch::Tensor& x, const CacheSlots& at);
  torch::nn::Linear to_q{nullptr}, to_k{nullptr}, to_v{nullptr}, to_out{nullptr};
  int64_t heads, head_dim;
  DecodeStatePtr state;
};
TORCH_MODULE(SelfAttention);

// GLU: "proj" Linear(D -> 8D); value * gelu(gate).
class GluImpl : public torch::nn::Module {
 public:
  GluImpl(int64_t dim, int64_t inner, DecodeStatePtr s = std::make_shared<DecodeState>())
      : proj(register_module("proj", torch::nn::Linear(dim, 2 * inner))), state(std::move(s)) {}
  torch::Tensor forward(const torch::Tensor& x);  // [.., D] -> [.., 4D]
  torch::nn::Linear proj;
  DecodeStatePtr state;
};
TORCH_MODULE(Glu);

// ff: "0" GLU, "2" Linear(4D -> D) ("1" is a parameterless dropout in the reference).
class GluFeedForwardImpl : public torch::nn::Module {
 public:
  explicit GluFeedForwardImpl(int64_t dim, DecodeStatePtr s = std::make_shared<DecodeState>());
  torch::Tensor forward(const torch::Tensor& x);  // [.., D] -> [.., D]
  Glu glu{nullptr};
  torch::nn::Linear out{nullptr};
  DecodeStatePtr state;
};
TORCH_MODULE(GluFeedForward);

class FeedForwardFnImpl : public torch::nn::Module {
 public:
  explicit FeedForwardFnImpl(int64_t dim, DecodeStatePtr s = std::make_shared<DecodeState>())
      : ff(register_module("ff", GluFeedForward(dim, std::move(s)))) {}
  torch::Tensor forward(const torch::Tensor& x) { return ff->forward(x); }
  GluFeedForward ff;
};
TORCH_MODULE(FeedForwardFn);

// One decoder layer: "0" norms slot, "1" the branch (attention or feed-forward).
// forward() is the branch alone (pre-norm, no residual): [B, T, D] -> [B, T, D].
class AttentionLayerImpl : public torch::nn::Module {
 public:
  AttentionLayerImpl(int64_t dim, int64_t heads, int64_t head_dim, DecodeStatePtr s = std::make_shared<DecodeState>());
  torch::Tensor forward(const torch::Tensor& x, const torch::Tensor& blocked, const CacheSlots& at = {});
  torch::Tensor forward_split(const torch::Tensor& x, int64_t prefix_len, const torch::Tensor& seq_bias);
  NormSlot norms{nullptr};
  SelfAttention attn{nullptr};
};
TORCH_MODULE(AttentionLayer);

class FeedForwardLayerImpl : public torch::nn::Module {
 public:
  explicit FeedForwardLayerImpl(int64_t dim, DecodeStatePtr s = std::make_shared<DecodeState>());
  torch::Tensor forward(const torch::Tensor& x);
  NormSlot norms{nullptr};
  FeedForwardFn fn{nullptr};
};
TORCH_MODULE(FeedForwardLayer);

class DecoderImpl : public torch::nn::Module {
 public:
  explicit DecoderImpl(const ModelConfig& c, DecodeStatePtr s = std::make_shared<DecodeState>());
  // Full forward. x [B, P + N, D]; the first `prefix_len` positions attend to each other
  // fully, the rest attend to the prefix and causally to the sequence. -> [B, P + N, D]
  // after the final norm. Attention skips the masked (prefix x sequence) block (forward_split).
  // [O(depth (P^2 + N (P+N)) D)]
  torch::Tensor forward(const torch::Tensor& x, int64_t prefix_len);
  // The same through the full (P+N)^2 score square with a mask: the reference path that
  // forward() is tested and benchmarked against. [O(depth (P+N)^2 D)]
  torch::Tensor forward_full_mask(const torch::Tensor& x, int64_t prefix_len);
  // The prefix x [1, P, D] as a step over P positions at slot 0 with the cache's prefix set
  // to [0, P) (so they all see each other). Returns nothing: the prefix outputs are never
  // needed by the heads. [O(depth P^2 D)]
  void prefill(KVCache& cache, const torch::Tensor& prefix);
  // T decoder positions x [1, T, D] at cache slots [slot, slot + T) (slot = prefix_len +
  // step index; writing there overwrites whatever a re-sampled step left). Position i
  // attends to the prefix and to slots [0, slot + i]. -> hidden [1, T, D] after the final
  // norm. [O(depth T (D^2 + (slot + T) D))]
  torch::Tensor step(KVCache& cache, const torch::Tensor& x, int64_t slot);
  // A batch of sequences one position each: x [B, 1, D], batch row b being cache sequence
  // rows.sequence[b] at slot rows.slot[b]; the weights are read once for all B, and each
  // row's result is the one it would get alone. -> [B, 1, D]. [O(depth (D^2 + B slot D))]
  torch::Tensor step_rows(KVCache& cache, const torch::Tensor& x, const DecodeRows& rows);

  torch::nn::ModuleList layers{nullptr};
  std::vector<AttentionLayer> attn_layers;
  std::vector<FeedForwardLayer> ff_layers;
  GammaNorm final_norm{nullptr};

 private:
  // The layers over x [B, T, D] (residuals, then the final norm): the one path of forward,
  // prefill and step. [O(depth B T (D^2 + keys D))]
  // split_prefix > 0: the full forward's split attention, `blocked` the sequence rows'
  // additive mask (0 / -inf, fp32). need_output false: the last layer only writes its keys
  // and values to the cache, and nothing is returned.
  torch::Tensor run_layers(torch::Tensor x, const torch::Tensor& blocked, KVCache* cache, int64_t start,
                           int64_t split_prefix = 0, const DecodeRows* rows = nullptr, bool need_output = true);
};
TORCH_MODULE(Decoder);

// Input kinds of the decoder sequence.
enum class InputKind : int64_t { Sos = 0, Sos2 = 1, Edge = 2 };

class TreeMeshGPTImpl : public torch::nn::Module {
 public:
  explicit TreeMeshGPTImpl(const ModelConfig& c);
  const ModelConfig& config() const { return config_; }

  // points [B, N, 3] -> latents [B, M, latent_dim] (before pc_adapter).
  torch::Tensor encode_points(const torch::Tensor& points);
  // latents -> decoder prefix [B, M, D].
  torch::Tensor prefix_from_latents(const torch::Tensor& latents);
  // Input embeddings. kind [B, N] (InputKind), u_q and v_q [B, N, 3] quantized (x, y, z)
  // positions (ignored where the kind does not use them), positions [N] int64 (0 = first
  // SOS) -> [B, N, D] including the sinusoidal position term, in the model's dtype.
  torch::Tensor embed_inputs(const torch::Tensor& kind, const torch::Tensor& u_q,
                             const torch::Tensor& v_q, const torch::Tensor& positions);
  // Heads. h [.., D] -> z logits [.., Q+2]; y logits [.., Q] given z [..] (int64, 0..Q-1);
  // x logits [.., Q] given z and y.
  torch::Tensor logits_z(const torch::Tensor& h);
  torch::Tensor logits_y(const torch::Tensor& h, const torch::Tensor& z);
  torch::Tensor logits_x(const torch::Tensor& h, const torch::Tensor& z, const torch::Tensor& y);

  // Sinusoidal position table rows: positions [N] -> [N, D] float32 (the reference's
  // get_positional_encoding, computed the same way in fp32).
  torch::Tensor positional_encoding(const torch::Tensor& positions) const;

  torch::Tensor dtype_probe() const { return sos_emb; }  // dtype/device of the weights
  // Converts the weights to `dtype` (kFloat or kBFloat16); the PointEmbed basis stays fp32
  // (pi * 2^7 in bf16 would shift projections by a tenth of a radian).
  void to_dtype(torch::Dtype dtype);
  // This model's CPU decode options and int8 weights, shared by all of its modules and by no
  // other model. [O(1)]
  DecodeState& decode_state() { return *state_; }
  const DecodeState& decode_state() const { return *state_; }

  torch::Tensor sos_emb, sos_emb_2;
  torch::nn::Linear fc_edges{nullptr}, fc_edges_2{nullptr};
  Decoder decoder{nullptr};
  torch::nn::Sequential head_coord1{nullptr}, head_coord2{nullptr}, head_coord3{nullptr};
  torch::nn::Embedding coord1_emb{nullptr}, coord2_emb{nullptr};
  CloudEncoder pc_encoder{nullptr};
  torch::nn::Linear pc_adapter{nullptr};

 private:
  ModelConfig config_;
  DecodeStatePtr state_;
};
TORCH_MODULE(TreeMeshGPT);

// Quantized coordinates -> floats on [-0.5, 0.5] (the reference's dequantize_verts_tensor).
torch::Tensor dequantize_tensor(const torch::Tensor& q, int bits);

// The state of a model as (key, tensor) pairs in registration order: parameters, then
// buffers. These are exactly the reference state-dict keys.
std::vector<std::pair<std::string, torch::Tensor>> model_state(TreeMeshGPTImpl& m);

// Int8 decoding (`--dtype int8`): every linear a decode step runs (the decoder's, the input
// embedding's, the heads') gets int8 weights with one scale per output row (gemv.hpp), held
// in the model's DecodeState; the bf16 weights are replaced by their dequantized values, so
// the prefill and scoring run the same numbers. Decode steps then read half the weight
// bytes. The model must be bf16 on the CPU. Returns the int8 bytes held. [O(weights)]
// Weights already quantized (an int8 weights file, ckpt/int8_weights.hpp) count as done: the
// int8 bytes are counted, nothing is quantized again.
int64_t quantize_for_decoding(TreeMeshGPTImpl& model);

}  // namespace treemesh
