// The decode kernels (kernels/gemv.hpp) on every ISA this machine runs, each against the
// scalar references: fp32/bf16 GEMV over shapes that cut every row block and input group,
// int8 bit for bit, the decode attention against a double-precision softmax attention, the
// bf16 softmax with masked rows, batches bit for bit equal to each input alone; and the
// TREEMESH_ISA cap. An ISA this CPU lacks is skipped, saying so.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <optional>
#include <random>
#include <string>
#include <vector>

#include "kernel_test_util.hpp"
#include "treemesh/kernels/gemv.hpp"
#include "treemesh/kernels/isa.hpp"

namespace treemesh {
namespace {

using test::from_bf16;
using test::split_ragged;
using test::split_two_threads;
using test::to_bf16;

// Every ISA, run under its override; one this CPU lacks is skipped.
class Kernels : public ::testing::TestWithParam<Isa> {
 protected:
  void SetUp() override {
    if (!isa_supported(GetParam()))
      GTEST_SKIP() << "this CPU (best: " << isa_name(cpu_isa()) << ") cannot run " << isa_name(GetParam());
    scope_.emplace(GetParam());
    std::printf("[ kernels  ] %s\n", gemv_kernel_name());  // which sub-feature bodies ran
  }
  void TearDown() override { scope_.reset(); }
  std::optional<ScopedIsa> scope_;
};

// Random values exact in bf16 when asked.
std::vector<float> normals(size_t n, bool bf16, std::mt19937& gen) {
  std::normal_distribution<float> normal(0.f, 1.f);
  std::vector<float> v(n);
  for (auto& f : v) f = bf16 ? from_bf16(to_bf16(normal(gen))) : normal(gen);
  return v;
}
std::vector<uint16_t> narrow(const std::vector<float>& v) {
  std::vector<uint16_t> o(v.size());
  for (size_t i = 0; i < v.size(); ++i) o[i] = to_bf16(v[i]);
  return o;
}

// The fp32/bf16 sweep: parts of `outs` rows over n inputs of width in, with or without
// biases; every output against the reference within the reordered sum's error bound, and
// each batch row bit for bit what its input gives alone.
void check_gemv(int64_t in, const std::vector<int64_t>& outs, int64_t n, bool bias, bool bf16, RowSplitter split,
                std::mt19937& gen) {
  const size_t es = bf16 ? 2 : 4;
  const auto xf = normals(size_t(n * in), bf16, gen);
  std::vector<std::vector<float>> Wf, bf;
  for (int64_t out : outs) {
    Wf.push_back(normals(size_t(out * in), bf16, gen));
    bf.push_back(normals(size_t(out), bf16, gen));
  }
  // the operands in the kernel's dtype (bytes), and its outputs, the reference's and alone's
  auto bytes = [&](const std::vector<float>& v) {
    std::vector<uint8_t> o(v.size() * es);
    if (bf16) {
      const auto h = narrow(v);
      std::memcpy(o.data(), h.data(), o.size());
    } else {
      std::memcpy(o.data(), v.data(), o.size());
    }
    return o;
  };
  const auto x = bytes(xf);
  std::vector<std::vector<uint8_t>> W, b, y, yr, ya;
  std::vector<GemvPart> parts, ref, alone;
  for (size_t p = 0; p < outs.size(); ++p) {
    W.push_back(bytes(Wf[p]));
    b.push_back(bytes(bf[p]));
    y.emplace_back(size_t(n * outs[p]) * es, 0xcd);
    yr.emplace_back(size_t(n * outs[p]) * es, 0xab);
    ya.emplace_back(size_t(outs[p]) * es, 0xef);
  }
  for (size_t p = 0; p < outs.size(); ++p) {
    parts.push_back({W[p].data(), bias ? b[p].data() : nullptr, y[p].data(), outs[p]});
    ref.push_back({W[p].data(), bias ? b[p].data() : nullptr, yr[p].data(), outs[p]});
    alone.push_back({W[p].data(), bias ? b[p].data() : nullptr, ya[p].data(), outs[p]});
  }
  gemv_parts(parts.data(), int(parts.size()), x.data(), in, bf16, split, n);
  gemv_parts_reference(ref.data(), int(ref.size()), x.data(), in, bf16, n);
  auto value = [&](const std::vector<uint8_t>& v, size_t i) {
    if (bf16) {
      uint16_t h;
      std::memcpy(&h, v.data() + i * 2, 2);
      return from_bf16(h);
    }
    float f;
    std::memcpy(&f, v.data() + i * 4, 4);
    return f;
  };
  for (size_t p = 0; p < outs.size(); ++p)
    for (int64_t k = 0; k < n; ++k)
      for (int64_t r = 0; r < outs[p]; ++r) {
        double mag = bias ? std::abs(bf[p][size_t(r)]) : 0;
        for (int64_t i = 0; i < in; ++i) mag += std::abs(double(Wf[p][size_t(r * in + i)]) * xf[size_t(k * in + i)]);
        const size_t o = size_t(k * outs[p] + r);
        const double got = value(y[p], o), want = value(yr[p], o);
        const double allowed = 2 * double(in + 1) * 6e-8 * mag + (bf16 ? std::abs(want) / 128 : 0) + 1e-30;
        ASSERT_LE(std::abs(got - want), allowed) << "in " << in << " part " << p << " row " << r << " input " << k
                                                 << " of " << n << (bf16 ? " bf16" : " fp32");
      }
  for (int64_t k = 0; k < n; ++k) {  // each input alone
    gemv_parts(alone.data(), int(alone.size()), x.data() + size_t(k * in) * es, in, bf16, split_ragged);
    for (size_t p = 0; p < outs.size(); ++p)
      ASSERT_EQ(0, std::memcmp(ya[p].data(), y[p].data() + size_t(k * outs[p]) * es, ya[p].size()))
          << "batch row " << k << " of " << n << " differs from the input alone (in " << in << ")";
  }
}

TEST_P(Kernels, GemvMatchesTheReferenceAndBatchesBitForBit) {
  std::mt19937 gen(7);
  const std::vector<std::vector<int64_t>> shapes = {{1}, {3, 13}, {65, 1, 3}};
  for (bool bf16 : {false, true})
    for (int64_t in : {1, 7, 33, 100, 257, 1000})
      for (size_t s = 0; s < shapes.size(); ++s)
        for (int64_t n = 1; n <= 7; ++n)
          check_gemv(in, shapes[s], n, (n + s) % 2 == 0, bf16, n % 2 ? split_ragged : split_two_threads, gen);
  EXPECT_EQ(gemv_available_fp32(), GetParam() != Isa::scalar);
  EXPECT_EQ(gemv_available_bf16(), GetParam() != Isa::scalar);
}

// Int8: bit for bit gemv_int8_reference, and each batch row its input alone; weights at the
// extremes (all +-127 against inputs at their maximum) check that no pair sum saturates.
TEST_P(Kernels, Int8GemvIsTheReferenceBitForBit) {
  std::mt19937 gen(11);
  std::uniform_int_distribution<int> wq(-127, 127);
  std::uniform_real_distribution<float> sc(0.001f, 0.1f);
  for (int64_t in : {1, 7, 33, 100, 257, 1000})
    for (int64_t out : {1, 3, 13, 65})
      for (int64_t n = 1; n <= 7; ++n) {
        const bool extreme = (in + out + n) % 5 == 0, bias = (n % 2) == 1;
        std::vector<int8_t> W(size_t(out * in));
        for (size_t i = 0; i < W.size(); ++i) W[i] = int8_t(extreme ? (i % 3 ? 127 : -127) : wq(gen));
        std::vector<float> scale(static_cast<size_t>(out));
        for (auto& s : scale) s = sc(gen);
        std::vector<int32_t> row_sum(static_cast<size_t>(out));
        int8_row_sums(W.data(), out, in, row_sum.data());
        auto xf = normals(size_t(n * in), true, gen);
        if (extreme)
          for (size_t i = 0; i < xf.size(); ++i) xf[i] = i % 2 ? 3.f : -3.f;
        if (n > 2)
          for (int64_t i = 0; i < in; ++i) xf[size_t(in + i)] = 0;  // a zero input: scale 1
        const auto x = narrow(xf), b = narrow(normals(size_t(out), true, gen));
        std::vector<uint16_t> y(size_t(n * out), 1), yr(size_t(n * out), 2), ya(size_t(out), 3);
        GemvInt8Part part{W.data(), scale.data(), row_sum.data(), bias ? b.data() : nullptr, y.data(), out};
        GemvInt8Part ref = part, one = part;
        ref.y = yr.data();
        one.y = ya.data();
        gemv_int8_parts(&part, 1, x.data(), in, n % 3 ? split_ragged : split_two_threads, n);
        gemv_int8_reference(&ref, 1, x.data(), in, n);
        ASSERT_EQ(y, yr) << "in " << in << " out " << out << " n " << n << (extreme ? " extreme" : "");
        for (int64_t k = 0; k < n; ++k) {
          gemv_int8_parts(&one, 1, x.data() + k * in, in, split_ragged);
          ASSERT_EQ(0, std::memcmp(ya.data(), y.data() + k * out, ya.size() * 2)) << "input " << k << " of " << n;
        }
      }
  EXPECT_EQ(gemv_available_int8(), GetParam() != Isa::scalar);
}

// attend_cached over a shared prefix and per-sequence tails, against softmax attention in
// double precision, and each query bit for bit the same as alone.
TEST_P(Kernels, AttendCachedIsSoftmaxAttentionAndBatchesBitForBit) {
  std::mt19937 gen(5);
  const int64_t heads = 3, prefix = 9, tail_stride = 40, slots = prefix + 4 * tail_stride;
  for (bool bf16 : {false, true})
    for (int64_t width : {8, 20, 32, 64, 128})
      for (int64_t n : {1, 2, 3, 7}) {
        const auto Kf = normals(size_t(heads * slots * width), bf16, gen);
        const auto Vf = normals(size_t(heads * slots * width), bf16, gen);
        const auto Kh = narrow(Kf), Vh = narrow(Vf);
        const void* K = bf16 ? static_cast<const void*>(Kh.data()) : Kf.data();
        const void* V = bf16 ? static_cast<const void*>(Vh.data()) : Vf.data();
        std::vector<int64_t> rows(static_cast<size_t>(n)), lens(static_cast<size_t>(n));
        for (int64_t b = 0; b < n; ++b) {
          rows[size_t(b)] = (b * 3 + 1) % 4;
          lens[size_t(b)] = b == 1 ? 5 : prefix + (b * 7) % (tail_stride - prefix + 1);  // one inside the prefix
        }
        const int64_t len_stride = tail_stride + 1;
        const auto q = normals(size_t(n * heads * width), false, gen);
        std::vector<float> out(q.size(), -1.f), scratch(size_t(n * heads * len_stride));
        const float scale = 1.f / std::sqrt(float(width));
        const AttendCache cache{K, V, bf16, slots, prefix, tail_stride};
        attend_cached(cache, rows.data(), lens.data(), n, q.data(), out.data(), scratch.data(), heads, len_stride,
                      width, scale, n % 2 ? split_ragged : split_two_threads);
        for (int64_t b = 0; b < n; ++b) {
          for (int64_t h = 0; h < heads; ++h) {
            const int64_t L = lens[size_t(b)];
            std::vector<double> p(static_cast<size_t>(L));
            double m = -INFINITY, sum = 0;
            auto row = [&](int64_t t) { return (h * slots + (t < prefix ? t : t + rows[size_t(b)] * tail_stride)) * width; };
            for (int64_t t = 0; t < L; ++t) {
              double s = 0;
              for (int64_t d = 0; d < width; ++d) s += double(Kf[size_t(row(t) + d)]) * q[size_t((b * heads + h) * width + d)];
              p[size_t(t)] = s * scale;
              m = std::max(m, p[size_t(t)]);
            }
            for (auto& v : p) sum += (v = std::exp(v - m));
            for (int64_t d = 0; d < width; ++d) {
              double o = 0;
              for (int64_t t = 0; t < L; ++t) o += p[size_t(t)] / sum * Vf[size_t(row(t) + d)];
              ASSERT_NEAR(out[size_t((b * heads + h) * width + d)], o, 2e-5 * (1 + std::abs(o)))
                  << "query " << b << " head " << h << " width " << width << (bf16 ? " bf16" : " fp32");
            }
          }
          std::vector<float> one(size_t(heads * width)), s1(size_t(heads * len_stride));
          attend_cached(cache, &rows[size_t(b)], &lens[size_t(b)], 1, q.data() + b * heads * width, one.data(),
                        s1.data(), heads, len_stride, width, scale, split_ragged);
          ASSERT_EQ(0, std::memcmp(one.data(), out.data() + b * heads * width, one.size() * 4))
              << "query " << b << " of " << n << " differs from itself alone (width " << width << ")";
        }
      }
}

// softmax_rows_bf16 against the double-precision softmax (one bf16 rounding apart), masked
// (-inf) entries exactly 0, a fully masked row all zeros, in place the same as not.
TEST_P(Kernels, SoftmaxRowsBf16HandlesMaskedRows) {
  std::mt19937 gen(3);
  for (int64_t len : {1, 5, 8, 16, 33, 100, 3000}) {
    const int64_t rows = 4;
    auto xf = normals(size_t(rows * len), true, gen);
    for (int64_t t = 0; t < len; ++t) {
      xf[size_t(len + t)] = -INFINITY;                                      // row 1: fully masked
      if (t % 3 == 1) xf[size_t(2 * len + t)] = -INFINITY;                 // row 2: every third
      xf[size_t(3 * len + t)] = from_bf16(to_bf16(xf[size_t(3 * len + t)] * 20));  // row 3: wide range
    }
    const auto x = narrow(xf);  // -inf narrows to 0xff80
    std::vector<uint16_t> y(x.size()), inplace = x;
    softmax_rows_bf16(x.data(), y.data(), rows, len, split_ragged);
    softmax_rows_bf16(inplace.data(), inplace.data(), rows, len, split_two_threads);
    ASSERT_EQ(y, inplace) << "len " << len;
    for (int64_t r = 0; r < rows; ++r) {
      double m = -INFINITY, sum = 0;
      for (int64_t t = 0; t < len; ++t) m = std::max(m, double(from_bf16(x[size_t(r * len + t)])));
      for (int64_t t = 0; t < len; ++t) {
        const double v = from_bf16(x[size_t(r * len + t)]);
        if (!std::isinf(v)) sum += std::exp(v - m);
      }
      for (int64_t t = 0; t < len; ++t) {
        const double v = from_bf16(x[size_t(r * len + t)]);
        const float got = from_bf16(y[size_t(r * len + t)]);
        if (std::isinf(v)) {
          ASSERT_EQ(y[size_t(r * len + t)], 0) << "masked entry " << t << " of row " << r << ", len " << len;
          continue;
        }
        const double want = std::exp(v - m) / sum;
        ASSERT_NEAR(got, want, want / 100 + 1e-30) << "row " << r << " entry " << t << " len " << len;
      }
    }
  }
}

INSTANTIATE_TEST_SUITE_P(EveryIsa, Kernels, ::testing::Values(Isa::scalar, Isa::avx2, Isa::avx512, Isa::neon),
                         [](const ::testing::TestParamInfo<Isa>& i) { return std::string(isa_name(i.param)); });

// active_isa() never exceeds the CPU: every override and every TREEMESH_ISA value is capped
// to what it has, an unknown name is ignored, the kernel name follows the ISA.
TEST(KernelsIsa, TheCapNeverExceedsTheCpu) {
  const Isa best = cpu_isa();
  EXPECT_TRUE(isa_supported(best));
  EXPECT_TRUE(isa_supported(Isa::scalar));
  EXPECT_TRUE(isa_supported(active_isa()));
  for (Isa isa : {Isa::scalar, Isa::avx2, Isa::avx512, Isa::neon}) {
    const Isa chosen = isa_for_setting(isa_name(isa));
    EXPECT_TRUE(isa_supported(chosen)) << isa_name(isa);
    EXPECT_EQ(chosen == isa, isa_supported(isa)) << isa_name(isa);
    {
      ScopedIsa scope(isa);
      EXPECT_EQ(active_isa(), chosen) << isa_name(isa);
      const std::string name = gemv_kernel_name();
      EXPECT_EQ(name.rfind(std::string("treemesh-") + isa_name(chosen), 0), 0u) << name;
    }
  }
  EXPECT_EQ(isa_for_setting("avx1024"), best);
  EXPECT_EQ(isa_for_setting(""), best);
  EXPECT_EQ(isa_for_setting(nullptr), best);
  EXPECT_EQ(isa_for_setting("scalar"), Isa::scalar);
#if defined(__x86_64__)
  EXPECT_EQ(isa_for_setting("neon"), Isa::scalar);  // another architecture's name
  EXPECT_NE(best, Isa::neon);
#elif defined(__aarch64__)
  EXPECT_EQ(best, Isa::neon);
  EXPECT_EQ(isa_for_setting("avx2"), Isa::scalar);
#endif
}

}  // namespace
}  // namespace treemesh
