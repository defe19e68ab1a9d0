// treemesh bench decode: decode tokens/s at batch 1 after a point-cloud prefix, with random
// weights, at step 100 and at step 10,000, against this machine's measured memory
// bandwidth (a step should cost about one read of the weights plus the KV cache).
#include <chrono>
#include <cstdio>
#include <sstream>

#include <nlohmann/json.hpp>

#include "command.hpp"
#include "full_commands.hpp"
#include "model_cli_util.hpp"
#include "treemesh/error.hpp"
#include "treemesh/kernels/gemv.hpp"
#include "treemesh/nn/device.hpp"
#include "treemesh/nn/treemeshgpt.hpp"

namespace treemesh::cli {
namespace {

using Clock = std::chrono::steady_clock;
double seconds_since(Clock::time_point t) { return std::chrono::duration<double>(Clock::now() - t).count(); }

struct BenchArgs {
  std::string preset = "paper-7bit";
  int64_t prefix = 2048, window = 16;
  std::string at = "100,10000";
  bool bf16 = false, json = false, torch_gemv = false, int8 = false;
  int64_t batch = 1;  // > 1: also time that many sequences decoded together
  std::string device = "cpu";
  std::string bf16_matmul = "auto";
  int threads = 0;
};

struct Bandwidth {
  double copy = 0, triad = 0, read = 0;  // bytes moved / s, best seen
  double best() const { return std::max({copy, triad, read}); }
};

// Best of a few copies, triads and sums over 512 MiB arrays (bytes moved / s). Decoding is
// a read stream, so the sum (reads only) is the fairest ceiling; all three are kept because
// this machine's bandwidth varies with its neighbours, and the fraction is against the best
// seen. [O(size)]
void measure_bandwidth(torch::Device dev, Bandwidth& bw) {
  const int64_t n = 128 * 1024 * 1024;  // floats: 512 MiB per array
  auto o = torch::TensorOptions().dtype(torch::kFloat).device(dev);
  auto a = torch::ones({n}, o), b = torch::ones({n}, o), c = torch::ones({n}, o);
  for (int r = 0; r < 4; ++r) {
    auto t = Clock::now();
    b.copy_(a);
    synchronize(dev);
    bw.copy = std::max(bw.copy, 2.0 * 4 * n / seconds_since(t));
    t = Clock::now();
    torch::add_out(a, b, c, 2.0);  // a = b + 2c
    synchronize(dev);
    bw.triad = std::max(bw.triad, 3.0 * 4 * n / seconds_since(t));
    t = Clock::now();
    a.sum().item<float>();
    bw.read = std::max(bw.read, 4.0 * n / seconds_since(t));
  }
}

// The GEMV kernel alone streaming a 512 MiB bf16 matrix (1024 inputs per row, the paper
// model's width) with the run's threads, n inputs at once: weight bytes / s, best of 4. The
// CPU only (LibTorch does the products elsewhere). [O(size)]
double measure_gemv(const DecodeState& state, int64_t n) {
  if (!gemv_available_bf16()) return 0;
  const int64_t in = 1024, out = 256 * 1024;
  auto W = torch::randn({out, in}).to(torch::kBFloat16), x = torch::randn({n, in}).to(torch::kBFloat16);
  auto y = torch::empty({n, out}, W.options());
  torch::nn::Linear lin(torch::nn::LinearOptions(in, out).bias(false));
  lin->weight.set_data(W);
  double best = 0;
  for (int r = 0; r < 4; ++r) {
    auto t = Clock::now();
    auto got = decode_linear(state, lin, x);
    best = std::max(best, double(W.numel() * 2) / seconds_since(t));
  }
  return best;
}

// The int8 GEMV kernel alone on the same shape (256 MiB of int8 weights plus one fp32 scale
// per row): weight bytes / s, best of 4. [O(size)]
double measure_gemv_int8(int64_t n) {
  if (!gemv_available_int8()) return 0;
  const int64_t in = 1024, out = 256 * 1024;
  auto W = torch::randint(-127, 128, {out, in}, torch::kInt8), scale = torch::rand({out});
  auto x = torch::randn({n, in}).to(torch::kBFloat16), y = torch::empty({n, out}, x.options());
  auto row_sum = torch::empty({out}, torch::kInt);
  int8_row_sums(W.data_ptr<int8_t>(), out, in, row_sum.data_ptr<int32_t>());
  const GemvInt8Part part{W.data_ptr<int8_t>(), scale.data_ptr<float>(), row_sum.data_ptr<int32_t>(), nullptr,
                          y.data_ptr(), out};
  const RowSplitter split = [](int64_t rows, void* ctx, void (*body)(void*, int64_t, int64_t)) {
    split_rows_parallel(rows, at::get_num_threads(), 8, ctx, body);
  };
  double best = 0;
  for (int r = 0; r < 4; ++r) {
    auto t = Clock::now();
    gemv_int8_parts(&part, 1, reinterpret_cast<const uint16_t*>(x.data_ptr()), in, split, n);
    best = std::max(best, double(W.numel() + out * 4) / seconds_since(t));
  }
  return best;
}

// Bytes of the weights one decode step reads: decoder, input embedding, three heads.
int64_t step_weight_bytes(TreeMeshGPTImpl& m) {
  int64_t b = 0;
  auto add = [&](torch::nn::Module& mod) {
    for (auto& p : mod.parameters()) b += p.numel() * int64_t(p.element_size());
  };
  add(*m.decoder);
  add(*m.fc_edges);
  add(*m.head_coord1);
  add(*m.head_coord2);
  add(*m.head_coord3);
  add(*m.pc_encoder->point_embed);
  return b;
}

int run_bench(const BenchArgs& a) {
  init_torch_threads(a.threads);
  torch::NoGradGuard ng;
  auto dev = parse_device(a.device);
  std::vector<int64_t> starts;
  {
    std::stringstream ss(a.at);
    std::string item;
    while (std::getline(ss, item, ','))
      if (!item.empty()) starts.push_back(std::stoll(item));
  }
  if (starts.empty()) fail("--at: no step given");
  Bandwidth bw;
  measure_bandwidth(dev, bw);

  ModelConfig cfg = model_preset(a.preset);
  torch::manual_seed(0);
  TreeMeshGPT m(cfg);
  m->eval();
  DecodeOptions& opt = m->decode_state().options;
  opt.fast_gemv = !a.torch_gemv;
  opt.bf16_matmul = a.bf16_matmul == "native"    ? Bf16Matmul::native
                    : a.bf16_matmul == "widened" ? Bf16Matmul::widened
                                                 : Bf16Matmul::automatic;
  m->to_dtype(a.bf16 ? torch::kBFloat16 : torch::kFloat);
  m->to(dev);
  auto dtype = m->dtype_probe().scalar_type();
  const int64_t P = a.prefix, Q = cfg.num_classes();
  const int64_t last = *std::max_element(starts.begin(), starts.end()) + a.window;
  const int64_t N = std::max<int64_t>(1, a.batch);
  if (a.int8 && (!a.bf16 || !dev.is_cpu())) usage_fail("--int8: needs --bf16 on the CPU (int8 decoding runs a bf16 model)");
  KVCache cache;
  cache.allocate(cfg.depth, cfg.heads, cfg.head_dim, P + last, torch::TensorOptions().dtype(dtype).device(dev), N, P);
  // The prefix: the point encoder over the model's input points, then the prefill through the
  // decoder; a bf16 prefill both ways (blocked bf16 attention, and the fp32 attention it
  // replaced) when the fast one applies.
  auto t0 = Clock::now();
  auto latents = m->prefix_from_latents(m->encode_points((torch::rand({1, cfg.input_points, 3}) - 0.5).to(dev)));
  synchronize(dev);
  const double encoder_s = seconds_since(t0);
  auto prefix = torch::randn({1, P, cfg.width}).to(dtype).to(dev);
  double prefill_fp32_attention_s = 0;
  const bool widened = a.bf16 && dev.is_cpu() && opt.bf16_widened();
  const bool compare_prefill = a.bf16 && dev.is_cpu() && !widened;  // widened: one attention path
  if (compare_prefill) {
    opt.fast_prefix = false;
    t0 = Clock::now();
    m->decoder->prefill(cache, prefix);
    prefill_fp32_attention_s = seconds_since(t0);
    opt.fast_prefix = true;
  }
  t0 = Clock::now();
  m->decoder->prefill(cache, prefix);
  synchronize(dev);
  const double prefill_s = seconds_since(t0);
  // Slots past the prefix hold random keys/values: a step's cost depends on its slot only
  // (it reads K/V [0, slot]); running 10,000 real steps first would measure the same thing.
  for (size_t l = 0; l < cache.k.size(); ++l) {
    cache.k[l].narrow(2, P, cache.k[l].size(2) - P).normal_();
    cache.v[l].narrow(2, P, cache.v[l].size(2) - P).normal_();
  }
  const int64_t weight_bytes = step_weight_bytes(*m);
  auto i64 = torch::TensorOptions().dtype(torch::kLong);
  nlohmann::ordered_json out;
  out["preset"] = a.preset;
  out["dtype"] = a.bf16 ? "bf16" : "fp32";
  out["device"] = a.device;
  out["threads"] = at::get_num_threads();
  out["gemv"] = opt.fast_gemv ? gemv_kernel_name() : "torch";
  out["prefix"] = P;
  out["parameters"] = parameter_count(cfg);
  out["step_weight_bytes"] = weight_bytes;
  out["encoder_seconds"] = encoder_s;
  out["prefill_seconds"] = prefill_s;
  if (a.bf16) out["prefill_products"] = widened ? "fp32 (bf16 weights widened)" : "bf16";
  if (compare_prefill) out["prefill_fp32_attention_seconds"] = prefill_fp32_attention_s;
  out["prefix_seconds"] = encoder_s + prefill_s;
  // the prefill's matrix products (the prefix alone: n = 0), all layers counted
  ModelConfig prefix_cfg = cfg;
  prefix_cfg.latent_queries = P;
  const ForwardFlops flops = forward_flops(prefix_cfg, 0);
  out["prefill_gflop"] = (flops.decoder_linear + flops.decoder_attention) / 1e9;
  out["prefill_gflops_achieved"] = (flops.decoder_linear + flops.decoder_attention) / prefill_s / 1e9;
  out["windows"] = nlohmann::json::array();
  // The windows once with the model's weights, then (--int8) again with int8 decode weights.
  auto time_windows = [&](const std::string& weights) {
  for (int64_t s0 : starts) {
    // one full token step: input embedding, decoder step, z, y and x heads; the time of each
    // part is summed into parts[] (item() forces completion on every device). `n` sequences
    // decode together (their rows of one batch), each with its own input and heads.
    double parts[3] = {0, 0, 0};
    auto run_step = [&](int64_t s, int64_t n) {
      auto t = Clock::now();
      auto kind = torch::full({n, 1}, int64_t(InputKind::Edge), i64);
      auto u = torch::randint(0, Q, {n, 1, 3}, i64), v = torch::randint(0, Q, {n, 1, 3}, i64);
      auto emb = m->embed_inputs(kind, u, v, torch::full({1}, s, i64));
      DecodeRows rows;
      for (int64_t b = 0; b < n; ++b) rows.sequence.push_back(b), rows.slot.push_back(P + s);
      synchronize(dev);
      parts[0] += seconds_since(t);
      t = Clock::now();
      auto h = m->decoder->step_rows(cache, emb, rows);
      synchronize(dev);
      parts[1] += seconds_since(t);
      t = Clock::now();  // the heads over every row at once, as generate runs them
      auto z = m->logits_z(h).argmax(-1).clamp_max(Q - 1);
      auto y = m->logits_y(h, z).argmax(-1);
      auto x = m->logits_x(h, z, y).argmax(-1).sum().item<int64_t>();
      parts[2] += seconds_since(t);
      return x;
    };
    for (int64_t n : N > 1 ? std::vector<int64_t>{1, N} : std::vector<int64_t>{1}) {
      run_step(s0, n);  // warm-up at this length
      parts[0] = parts[1] = parts[2] = 0;
      auto t = Clock::now();
      for (int64_t s = s0; s < s0 + a.window; ++s) run_step(s, n);
      const double sec = seconds_since(t) / double(a.window);  // per step of all n
      const int64_t kv = cache.bytes_read_at(P + s0 + a.window / 2);
      nlohmann::ordered_json w;
      w["step"] = s0;
      w["weights"] = weights;
      w["sequences"] = n;
      w["tokens_per_second"] = double(n) / sec;
      w["ms_per_step"] = sec * 1e3;
      w["ms_per_token"] = sec * 1e3 / double(n);
      w["kv_bytes_read"] = kv;
      w["achieved_GBps"] = double(weight_bytes + kv) / sec / 1e9;
      w["ms_embed"] = parts[0] * 1e3 / double(a.window);
      w["ms_decoder"] = parts[1] * 1e3 / double(a.window);
      w["ms_heads"] = parts[2] * 1e3 / double(a.window);
      out["windows"].push_back(w);
    }
  }
  };
  time_windows(a.bf16 ? "bf16" : "fp32");
  int64_t int8_bytes = 0;
  if (a.int8) {
    const auto tq = Clock::now();
    int8_bytes = quantize_for_decoding(*m);
    out["int8_quantize_seconds"] = seconds_since(tq);
    out["int8_weight_bytes"] = int8_bytes;
    time_windows("int8");
  }
  measure_bandwidth(dev, bw);  // again: the best of before and after the windows
  if (dev.is_cpu() && opt.fast_gemv) {
    out["gemv_GBps"] = measure_gemv(m->decode_state(), 1) / 1e9;
    if (N > 1) out["gemv_batch_GBps"] = measure_gemv(m->decode_state(), N) / 1e9;
    if (a.int8) out["gemv_int8_GBps"] = measure_gemv_int8(1) / 1e9;
    if (a.int8 && N > 1) out["gemv_int8_batch_GBps"] = measure_gemv_int8(N) / 1e9;
  }
  out["bandwidth_copy_GBps"] = bw.copy / 1e9;
  out["bandwidth_triad_GBps"] = bw.triad / 1e9;
  out["bandwidth_read_GBps"] = bw.read / 1e9;
  for (auto& w : out["windows"]) {  // one sequence's bytes: the weights and its KV cache
    const double sec = w["ms_per_step"].get<double>() / 1e3;
    w["bandwidth_fraction"] = double(weight_bytes + w["kv_bytes_read"].get<int64_t>()) / sec / bw.best();
    w["weights_only_fraction"] = double(weight_bytes) / sec / bw.best();
  }
  // each batched window against the single-sequence window at the same step
  for (auto& w : out["windows"])
    for (auto& other : out["windows"]) {
      if (other["step"] != w["step"]) continue;
      if (w["sequences"].get<int64_t>() > 1 && other["sequences"].get<int64_t>() == 1 && other["weights"] == w["weights"])
        w["time_vs_one_sequence"] = w["ms_per_step"].get<double>() / other["ms_per_step"].get<double>();
      if (w["weights"] == "int8" && other["weights"] == "bf16" && other["sequences"] == w["sequences"])
        w["speedup_vs_bf16"] = other["ms_per_step"].get<double>() / w["ms_per_step"].get<double>();
    }
  if (a.json) {
    std::printf("%s\n", out.dump(2).c_str());
  } else {
    std::printf("bench decode: %s %s on %s, %d threads, %s GEMV\n", a.preset.c_str(), a.bf16 ? "bf16" : "fp32",
                a.device.c_str(), at::get_num_threads(), opt.fast_gemv ? gemv_kernel_name() : "torch");
    std::printf("prefix %lld: point encoder %.2f s + prefill %.2f s (%.0f GFLOP at %.0f GFLOP/s) = %.2f s", (long long)P,
                encoder_s, prefill_s, out["prefill_gflop"].get<double>(), out["prefill_gflops_achieved"].get<double>(),
                encoder_s + prefill_s);
    if (compare_prefill)
      std::printf(" (prefill with the fp32 attention path: %.2f s, %.2fx)", prefill_fp32_attention_s,
                  prefill_fp32_attention_s / std::max(1e-9, prefill_s));
    if (widened) std::printf(" (products in fp32 over the bf16 weights: this CPU has no AVX512-BF16)");
    std::printf("\nmemory bandwidth (best before/after): copy %.1f GB/s, triad %.1f GB/s, read %.1f GB/s; weights "
                "read per step %.1f MB\n", bw.copy / 1e9, bw.triad / 1e9, bw.read / 1e9, double(weight_bytes) / 1e6);
    if (a.int8)
      std::printf("int8 decode weights: %.1f MB, quantized in %.2f s\n", double(int8_bytes) / 1e6,
                  out["int8_quantize_seconds"].get<double>());
    if (out.contains("gemv_GBps")) {
      std::printf("GEMV kernel alone (512 MiB of bf16 weights): %.1f GB/s = %.0f%% of the best plain read",
                  out["gemv_GBps"].get<double>(), 100 * out["gemv_GBps"].get<double>() * 1e9 / bw.read);
      if (out.contains("gemv_batch_GBps"))
        std::printf("; %lld inputs at once: %.1f GB/s", (long long)N, out["gemv_batch_GBps"].get<double>());
      std::printf("\n");
    }
    if (out.contains("gemv_int8_GBps")) {
      std::printf("int8 GEMV kernel alone (256 MiB of int8 weights): %.1f GB/s = %.0f%% of the best plain read",
                  out["gemv_int8_GBps"].get<double>(), 100 * out["gemv_int8_GBps"].get<double>() * 1e9 / bw.read);
      if (out.contains("gemv_int8_batch_GBps"))
        std::printf("; %lld inputs at once: %.1f GB/s", (long long)N, out["gemv_int8_batch_GBps"].get<double>());
      std::printf("\n");
    }
    for (auto& w : out["windows"]) {
      const int64_t n = w["sequences"].get<int64_t>();
      std::printf("step %6lld x%lld %s: %8.2f tokens/s  %8.2f ms/step  KV %.1f MB/seq  %.1f%% of bandwidth (one sequence's bytes)",
                  (long long)w["step"].get<int64_t>(), (long long)n, w["weights"].get<std::string>().c_str(),
                  w["tokens_per_second"].get<double>(),
                  w["ms_per_step"].get<double>(), double(w["kv_bytes_read"].get<int64_t>()) / 1e6,
                  100 * w["bandwidth_fraction"].get<double>());
      if (w.contains("time_vs_one_sequence"))
        std::printf("  = %.2fx the time of one sequence", w["time_vs_one_sequence"].get<double>());
      if (w.contains("speedup_vs_bf16")) std::printf("  %.2fx bf16's tokens/s", w["speedup_vs_bf16"].get<double>());
      std::printf("\n");
    }
    for (auto& w : out["windows"])
      std::printf("step %6lld x%lld %s: embed %.2f ms, decoder %.2f ms, heads %.2f ms\n",
                  (long long)w["step"].get<int64_t>(), (long long)w["sequences"].get<int64_t>(),
                  w["weights"].get<std::string>().c_str(), w["ms_embed"].get<double>(), w["ms_decoder"].get<double>(),
                  w["ms_heads"].get<double>());
  }
  return 0;
}

const bool registered = add_command(
    "bench decode", std::string(full_command_help("bench decode")),
                                    [](CLI::App& sub) {
  auto a = std::make_shared<BenchArgs>();
  sub.add_option("--preset", a->preset, "model preset (paper-7bit, paper-9bit, small, tiny)")->capture_default_str();
  sub.add_option("--prefix", a->prefix, "prefix length (point latents)")->capture_default_str();
  sub.add_option("--steps,--window", a->window, "steps timed per measurement window")->capture_default_str();
  sub.add_option("--at", a->at, "comma-separated step indices where windows start")->capture_default_str();
  sub.add_flag("--bf16", a->bf16, "bf16 weights and KV cache");
  sub.add_flag("--json", a->json, "print JSON");
  sub.add_flag("--torch-gemv", a->torch_gemv, "use torch::linear for the decode GEMVs (comparison)");
  sub.add_flag("--int8", a->int8,
               "then time the same windows again with int8 decode weights (generate --dtype int8); needs --bf16");
  sub.add_option("--batch", a->batch,
                 "also time N sequences decoding together (generate --samples N), beside one")
      ->check(CLI::Range(int64_t{1}, kDecodeBatchRows));
  sub.add_option("--device", a->device, "cpu or cuda[:N]")->capture_default_str();
  sub.add_option("--bf16-matmul", a->bf16_matmul,
                 "a bf16 model's many-row products on the CPU: auto (fp32 over widened weights where the CPU "
                 "lacks AVX512-BF16), native (LibTorch's bf16 GEMM) or widened")
      ->check(CLI::IsMember({"auto", "native", "widened"}))
      ->capture_default_str();
  add_threads_option(sub, a->threads);
  return [a] { return run_bench(*a); };
});

}  // namespace
}  // namespace treemesh::cli
