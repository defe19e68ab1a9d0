// The decode kernels of kernels/gemv.hpp on the active ISA (AVX-512, AVX2 or NEON): the GEMVs
// against the scalar reference over a sweep of shapes, the single-query attention against
// LibTorch's softmax attention, and decode_linear on the kernels. Every kernel runs on every
// ISA (the scalar one too); only the decode_linear test skips, saying so, where the active ISA
// has no vector kernel (TREEMESH_ISA=scalar or an old CPU): there decode_linear is LibTorch's.
// tests/core/kernels_test.cpp runs every ISA in one process.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <random>

#include "model_test_util.hpp"
#include "treemesh/ckpt/int8_weights.hpp"
#include "core/kernel_test_util.hpp"
#include "treemesh/kernels/gemv.hpp"
#include "treemesh/nn/treemeshgpt.hpp"

namespace treemesh {
namespace {

using test::from_bf16;
using test::split_ragged;
using test::split_two_threads;
using test::to_bf16;

// One sweep case: `outs` parts (rows each) over one x of width `in`, with or without biases.
// Returns the worst |kernel - reference| over the allowed error (pass: < 1).
double worst_error_ratio(int64_t in, const std::vector<int64_t>& outs, bool bias, bool bf16, RowSplitter split,
                         std::mt19937& gen) {
  std::normal_distribution<float> normal(0.f, 1.f);
  auto fill = [&](size_t n) {
    std::vector<float> v(n);
    for (auto& f : v) f = bf16 ? from_bf16(to_bf16(normal(gen))) : normal(gen);  // exact in bf16
    return v;
  };
  auto narrow = [](const std::vector<float>& v) {
    std::vector<uint16_t> o(v.size());
    for (size_t i = 0; i < v.size(); ++i) o[i] = to_bf16(v[i]);
    return o;
  };
  const std::vector<float> x = fill(size_t(in));
  const std::vector<uint16_t> xb = narrow(x);
  struct Part {
    std::vector<float> W, b, y, want;
    std::vector<uint16_t> Wb, bb, yb, wantb;
  };
  std::vector<Part> parts(outs.size());
  std::vector<GemvPart> kernel, reference;
  for (size_t p = 0; p < outs.size(); ++p) {
    Part& q = parts[p];
    const size_t n = size_t(outs[p]);
    q.W = fill(n * size_t(in));
    if (bias) q.b = fill(n);
    q.Wb = narrow(q.W), q.bb = narrow(q.b);
    q.y.assign(n, NAN), q.want.assign(n, NAN), q.yb.assign(n, 0xffff), q.wantb.assign(n, 0xffff);
    const void* W = bf16 ? static_cast<const void*>(q.Wb.data()) : q.W.data();
    const void* b = !bias ? nullptr : bf16 ? static_cast<const void*>(q.bb.data()) : q.b.data();
    kernel.push_back({W, b, bf16 ? static_cast<void*>(q.yb.data()) : q.y.data(), outs[p]});
    reference.push_back({W, b, bf16 ? static_cast<void*>(q.wantb.data()) : q.want.data(), outs[p]});
  }
  const void* xp = bf16 ? static_cast<const void*>(xb.data()) : x.data();
  gemv_parts(kernel.data(), int(kernel.size()), xp, in, bf16, split);
  gemv_parts_reference(reference.data(), int(reference.size()), xp, in, bf16);
  double worst = 0;
  for (auto& q : parts)
    for (size_t r = 0; r < q.y.size(); ++r) {
      double magnitude = bias ? std::abs(q.b[r]) : 0;  // sum |w x| + |b|: the summation error scale
      for (int64_t i = 0; i < in; ++i) magnitude += std::abs(double(q.W[r * size_t(in) + size_t(i)]) * x[size_t(i)]);
      // two fp32 sums in different orders: each within in * 2^-24 * magnitude of the exact
      double allowed = 2.0 * double(in + 1) * std::ldexp(magnitude, -24) + 1e-30;
      double got = q.y[r], want = q.want[r];
      if (bf16) {  // then each rounded once: one bf16 step apart at most
        got = from_bf16(q.yb[r]), want = from_bf16(q.wantb[r]);
        allowed += std::ldexp(std::abs(want), -7);
      }
      const double ratio = std::isfinite(got) ? std::abs(got - want) / allowed : INFINITY;
      worst = std::max(worst, ratio);
    }
  return worst;
}

// Widths around the 16- and 32-lane vectors and their tails, row counts around the 8- and
// 4-row blocks, one and three parts (rows numbered across parts), biases or none, one
// serial range, ragged ranges and two OpenMP threads.
void sweep(bool bf16) {
  std::mt19937 gen(bf16 ? 11 : 12);
  struct Split {
    const char* name;
    RowSplitter fn;
  };
  const Split splits[] = {
      {"serial", [](int64_t rows, void* ctx, void (*body)(void*, int64_t, int64_t)) { body(ctx, 0, rows); }},
      {"ragged", split_ragged},
      {"2 threads", split_two_threads}};
  for (int64_t in : {1, 7, 15, 16, 17, 31, 32, 33, 63, 64, 65, 100, 257, 1024})
    for (int64_t out : {1, 3, 4, 5, 8, 9, 12, 17, 130})
      for (bool three : {false, true})
        for (bool bias : {false, true})
          for (const Split& s : splits) {
            const std::vector<int64_t> outs = three ? std::vector<int64_t>{out, out + 3, 5} : std::vector<int64_t>{out};
            EXPECT_LT(worst_error_ratio(in, outs, bias, bf16, s.fn, gen), 1.0)
                << (bf16 ? "bf16" : "fp32") << " in " << in << " out " << out << (three ? " x3 parts" : "")
                << (bias ? " +bias" : "") << " " << s.name;
          }
}

TEST(ModelGemv, Fp32KernelMatchesTheScalarReference) {
  sweep(false);
}

TEST(ModelGemv, Bf16KernelMatchesTheScalarReference) {
  sweep(true);
}

// The reference itself against a sum in double: it is the definition, so it must be right.
TEST(ModelGemv, ScalarReferenceIsTheMatrixVectorProduct) {
  const float W[6] = {1, 2, 3, -4, 5, 0.5f}, x[3] = {0.25f, -1, 2}, b[2] = {10, -10};
  float y[2];
  GemvPart p{W, b, y, 2};
  gemv_parts_reference(&p, 1, x, 3, false);
  EXPECT_FLOAT_EQ(y[0], 1 * 0.25f - 2 + 6 + 10);
  EXPECT_FLOAT_EQ(y[1], -1 - 5 + 1 - 10);
  uint16_t Wb[6], xb[3], yb[2];
  for (int i = 0; i < 6; ++i) Wb[i] = to_bf16(W[i]);
  for (int i = 0; i < 3; ++i) xb[i] = to_bf16(x[i]);
  GemvPart pb{Wb, nullptr, yb, 2};
  gemv_parts_reference(&pb, 1, xb, 3, true);
  EXPECT_FLOAT_EQ(from_bf16(yb[0]), 4.25f);
  EXPECT_FLOAT_EQ(from_bf16(yb[1]), -5.0f);
}

// decode_linear on the kernels: bf16 out for bf16 in, the reference's numbers; with the
// kernels switched off it is exactly linear_forward: Linear::forward, or its fp32 form over
// widened bf16 weights where LibTorch's bf16 GEMM is slow.
TEST(ModelGemv, DecodeLinearRunsTheKernelsAndFallsBackToForward) {
  if (!gemv_available_bf16()) GTEST_SKIP() << "no vector kernel on the active ISA (" << gemv_kernel_name() << ")";
  torch::NoGradGuard ng;
  torch::manual_seed(4);
  for (auto [in, out] : {std::pair<int64_t, int64_t>{1024, 130}, {51, 7}, {96, 33}}) {
    torch::nn::Linear lin(in, out);
    for (auto dtype : {torch::kFloat, torch::kBFloat16}) {
      lin->to(dtype);
      auto x = torch::randn({1, 1, in}).to(dtype);
      DecodeState state;
      test::FastGemvScope on(state, true);
      auto got = decode_linear(state, lin, x);
      ASSERT_EQ(got.sizes(), (std::vector<int64_t>{1, 1, out}));
      ASSERT_EQ(got.scalar_type(), dtype);
      auto want = torch::empty_like(got);
      GemvPart part{lin->weight.data_ptr(), lin->bias.data_ptr(), want.data_ptr(), out};
      gemv_parts_reference(&part, 1, x.data_ptr(), in, dtype == torch::kBFloat16);
      const double scale = want.to(torch::kFloat).abs().max().item<double>();
      const double tol = dtype == torch::kBFloat16 ? 1.0 / 128 * scale : 1e-5 * (1 + scale);
      EXPECT_LE((got.to(torch::kFloat) - want.to(torch::kFloat)).abs().max().item<double>(), tol) << in << "x" << out;
      // every split of the rows gives the same bits: on the calling thread, or on all threads
      state.options.parallel_min_bytes = 0;
      EXPECT_TRUE(torch::equal(decode_linear(state, lin, x), got)) << "split " << in << "x" << out;
      state.options.parallel_min_bytes = int64_t{1} << 40;
      EXPECT_TRUE(torch::equal(decode_linear(state, lin, x), got)) << "one thread " << in << "x" << out;
      test::FastGemvScope off(state, false);
      EXPECT_TRUE(torch::equal(decode_linear(state, lin, x), linear_forward(state, lin, x))) << "fallback " << in << "x" << out;
      state.options.bf16_matmul = Bf16Matmul::native;
      EXPECT_TRUE(torch::equal(decode_linear(state, lin, x), lin->forward(x))) << "native fallback " << in << "x" << out;
    }
  }
}

// Batched decoding: n inputs through one call give, bit for bit, what each gives alone, for
// every group size of the kernels (1 to 4 inputs per register group, then more groups),
// widths with and without vector tails, row counts around the row blocks, both dtypes, and
// the two-thread split.
TEST(ModelGemv, BatchedRowsEqualEachInputAloneBitForBit) {
  std::mt19937 gen(21);
  std::normal_distribution<float> normal(0.f, 1.f);
  for (bool bf16 : {false, true})
    for (int64_t in : {33, 64, 1024})
      for (int64_t out : {5, 17, 130})
        for (int64_t n : {1, 2, 3, 4, 5, 6, 7, 9, 11, 16}) {
          const size_t es = bf16 ? 2 : 4;
          std::vector<uint8_t> W(size_t(out * in) * es), b(size_t(out) * es), x(size_t(n * in) * es);
          auto fill = [&](std::vector<uint8_t>& v) {
            for (size_t i = 0; i < v.size() / es; ++i) {
              const float f = normal(gen);
              if (bf16) {
                const uint16_t h = to_bf16(f);
                std::memcpy(v.data() + 2 * i, &h, 2);
              } else {
                std::memcpy(v.data() + 4 * i, &f, 4);
              }
            }
          };
          fill(W), fill(b), fill(x);
          std::vector<uint8_t> batched(size_t(n * out) * es), alone(size_t(n * out) * es);
          GemvPart part{W.data(), b.data(), batched.data(), out};
          gemv_parts(&part, 1, x.data(), in, bf16, split_two_threads, n);
          for (int64_t k = 0; k < n; ++k) {
            GemvPart one{W.data(), b.data(), alone.data() + size_t(k * out) * es, out};
            gemv_parts(&one, 1, x.data() + size_t(k * in) * es, in, bf16, split_ragged);
          }
          EXPECT_EQ(batched, alone) << (bf16 ? "bf16" : "fp32") << " in " << in << " out " << out << " n " << n;
        }
}

// Int8 weights times int8 inputs: the kernel equals its scalar definition bit for bit (exact
// integer sums), a batch each input alone, and the result stays within the two roundings
// (weights and inputs, half a step each) of the bf16 product.
TEST(ModelGemv, Int8KernelMatchesItsDefinitionAndBatches) {
  std::mt19937 gen(33);
  std::normal_distribution<float> normal(0.f, 1.f);
  for (int64_t in : {31, 64, 1000})
    for (int64_t out : {3, 17, 130})
      for (int64_t n : {1, 4, 5, 6, 11}) {
        std::vector<uint16_t> W(static_cast<size_t>(out * in)), x(static_cast<size_t>(n * in)), b(static_cast<size_t>(out));
        for (auto& v : W) v = to_bf16(normal(gen));
        for (auto& v : x) v = to_bf16(normal(gen));
        for (auto& v : b) v = to_bf16(normal(gen));
        for (int64_t i = 0; i < in; ++i) x[size_t(i)] = 0;  // an all-zero input (scale 1)
        std::vector<int8_t> Wq(W.size());
        std::vector<float> scale(static_cast<size_t>(out));
        std::vector<int32_t> row_sum(static_cast<size_t>(out));
        quantize_rows_int8(W.data(), out, in, Wq.data(), scale.data());
        int8_row_sums(Wq.data(), out, in, row_sum.data());
        std::vector<uint16_t> got(static_cast<size_t>(n * out)), want(static_cast<size_t>(n * out)), alone(static_cast<size_t>(n * out));
        GemvInt8Part part{Wq.data(), scale.data(), row_sum.data(), b.data(), got.data(), out};
        gemv_int8_parts(&part, 1, x.data(), in, split_two_threads, n);
        GemvInt8Part ref{Wq.data(), scale.data(), row_sum.data(), b.data(), want.data(), out};
        gemv_int8_reference(&ref, 1, x.data(), in, n);
        for (int64_t k = 0; k < n; ++k) {
          GemvInt8Part one{Wq.data(), scale.data(), row_sum.data(), b.data(), alone.data() + k * out, out};
          gemv_int8_parts(&one, 1, x.data() + k * in, in, split_ragged);
        }
        EXPECT_EQ(got, want) << "in " << in << " out " << out << " n " << n;
        EXPECT_EQ(got, alone) << "in " << in << " out " << out << " n " << n;
        for (int64_t k = 0; k < n; ++k) {
          float amax = 0;
          for (int64_t j = 0; j < in; ++j) amax = std::max(amax, std::abs(from_bf16(x[k * in + j])));
          const double sx = amax > 0 ? amax / 127.0 : 1.0;
          for (int64_t r = 0; r < out; ++r) {
            double exact = from_bf16(b[r]), bound = 0;
            for (int64_t j = 0; j < in; ++j) {
              const double w = from_bf16(W[r * in + j]), xv = from_bf16(x[k * in + j]);
              exact += w * xv;
              bound += 0.5 * scale[r] * std::abs(xv) + 0.5 * sx * (std::abs(w) + 0.5 * scale[r]);
            }
            const double g = from_bf16(got[k * out + r]);
            EXPECT_LE(std::abs(g - exact), bound + std::ldexp(std::abs(g), -7) + 1e-6)
                << "in " << in << " out " << out << " n " << n << " row " << r << " input " << k;
          }
        }
      }
}

// Batched attention over a cache whose prefix is stored once: each query's output is bit for
// bit the single-query kernel's over a contiguous copy of its own slots, for sequences of
// different lengths, 1 to 6 queries, a head width with a register path (64) and one without
// (48), fp32 and bf16 caches.
TEST(ModelGemv, AttendCachedBatchEqualsEachQueryAloneBitForBit) {
  torch::manual_seed(8);
  for (int64_t width : {48, 64})
    for (bool bf16 : {false, true})
      for (int64_t n : {1, 3, 5, 6, 7, 13}) {
        const int64_t heads = 3, prefix = 37, tail = 20, slots = prefix + n * tail;
        const auto dtype = bf16 ? torch::kBFloat16 : torch::kFloat;
        auto K = (torch::randn({heads, slots, width}) * 2).to(dtype), V = torch::randn({heads, slots, width}).to(dtype);
        auto q = torch::randn({n, heads * width});
        std::vector<int64_t> seq(static_cast<size_t>(n), 0), lens(static_cast<size_t>(n), 0);
        for (int64_t b = 0; b < n; ++b) seq[b] = n - 1 - b, lens[b] = prefix + 1 + (b * 7) % tail;
        const int64_t stride = *std::max_element(lens.begin(), lens.end());
        auto out = torch::empty({n, heads * width}), scratch = torch::empty({n * heads * stride});
        const float scale = 0.125f;
        attend_cached({K.data_ptr(), V.data_ptr(), bf16, slots, prefix, tail}, seq.data(), lens.data(), n,
                      q.data_ptr<float>(), out.data_ptr<float>(), scratch.data_ptr<float>(), heads, stride, width,
                      scale, split_two_threads);
        for (int64_t b = 0; b < n; ++b) {
          const int64_t len = lens[b];
          auto own = torch::cat({K.narrow(1, 0, prefix), K.narrow(1, prefix + seq[b] * tail, len - prefix)}, 1).contiguous();
          auto own_v = torch::cat({V.narrow(1, 0, prefix), V.narrow(1, prefix + seq[b] * tail, len - prefix)}, 1).contiguous();
          auto qb = q[b].contiguous();
          auto alone = torch::empty({heads * width}), s1 = torch::empty({heads * len});
          if (bf16)
            attend_one_bf16(reinterpret_cast<const uint16_t*>(own.data_ptr()),
                            reinterpret_cast<const uint16_t*>(own_v.data_ptr()), qb.data_ptr<float>(),
                            alone.data_ptr<float>(), s1.data_ptr<float>(), heads, len, len, width, scale, split_ragged);
          else
            attend_one_fp32(own.data_ptr<float>(), own_v.data_ptr<float>(), qb.data_ptr<float>(), alone.data_ptr<float>(),
                            s1.data_ptr<float>(), heads, len, len, width, scale, split_ragged);
          EXPECT_TRUE(torch::equal(out[b], alone)) << "width " << width << (bf16 ? " bf16" : " fp32") << " n " << n
                                                   << " query " << b;
        }
      }
}

// The single-query attention kernels against LibTorch's softmax attention, for the head
// widths with a register path (32, 64, 96, 128), one without (48), lengths that are not a
// multiple of the 16-lane exp, and scores large enough to need the max shift.
TEST(ModelGemv, AttendOneMatchesSoftmaxAttention) {
  torch::manual_seed(6);
  auto split = [](int64_t rows, void* ctx, void (*body)(void*, int64_t, int64_t)) {
    split_rows_parallel(rows, 2, 1, ctx, body);
  };
  for (int64_t width : {32, 48, 64, 96, 128})
    for (int64_t len : {1, 17, 300}) {
      const int64_t heads = 3, capacity = len + 5;
      auto K = torch::randn({heads, capacity, width}) * 3, V = torch::randn({heads, capacity, width});
      auto q = torch::randn({heads, width});
      const float scale = 1.0f / std::sqrt(float(width));
      auto want = torch::matmul(
          torch::softmax(torch::matmul(q.unsqueeze(1), K.narrow(1, 0, len).transpose(1, 2)) * scale, -1),
          V.narrow(1, 0, len)).squeeze(1);
      auto out = torch::empty({heads, width}), scratch = torch::empty({heads * len});
      attend_one_fp32(K.data_ptr<float>(), V.data_ptr<float>(), q.data_ptr<float>(), out.data_ptr<float>(),
                      scratch.data_ptr<float>(), heads, capacity, len, width, scale, split);
      EXPECT_LT((out - want).abs().max().item<double>(), 1e-5) << width << " " << len;
      // bf16 cache: the same numbers as fp32 over the bf16-rounded keys and values
      auto Kb = K.to(torch::kBFloat16), Vb = V.to(torch::kBFloat16);
      auto want_b = torch::matmul(torch::softmax(torch::matmul(q.unsqueeze(1), Kb.to(torch::kFloat).narrow(1, 0, len)
                                                                                .transpose(1, 2)) * scale, -1),
                                  Vb.to(torch::kFloat).narrow(1, 0, len)).squeeze(1);
      attend_one_bf16(reinterpret_cast<const uint16_t*>(Kb.data_ptr()), reinterpret_cast<const uint16_t*>(Vb.data_ptr()),
                      q.data_ptr<float>(), out.data_ptr<float>(), scratch.data_ptr<float>(), heads, capacity, len,
                      width, scale, split);
      EXPECT_LT((out - want_b).abs().max().item<double>(), 1e-5) << "bf16 " << width << " " << len;
    }
}

}  // namespace
}  // namespace treemesh
