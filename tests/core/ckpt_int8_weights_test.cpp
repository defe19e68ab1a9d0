// Int8 weights files: which tensors are quantized, the quantize / dequantize arithmetic, and
// `convert-weights --dtype int8` on the bundled model (.tmw and safetensors) read back
// through WeightsSource: the reference layout, every int8 weight paired with its scale,
// dequantized values equal to quantizing the bf16 weights here, and a round trip back to
// bf16. Malformed scales are refused in one line naming the tensor.
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <map>

#include "ckpt_test_util.hpp"
#include "treemesh/util/dtype.hpp"
#include "treemesh/ckpt/int8_weights.hpp"
#include "treemesh/ckpt/state_dict_layout.hpp"
#include "treemesh/ckpt/weights_source.hpp"
#include "treemesh/error.hpp"
#include "treemesh/ckpt/safetensors_file.hpp"

using namespace treemesh;

namespace {

const std::string kBundled = treemesh::test::fixtures_dir() + "/../../models/default/model.tmw";

std::pair<int, std::string> run_cli(const std::string& args) {
  const std::string log = ckpt_test::scratch("int8_cli.log");
  const int rc = std::system((treemesh::test::cli() + " " + args + " > " + log + " 2>&1").c_str());
  return {WEXITSTATUS(rc), ckpt_test::slurp(log)};
}

std::vector<uint16_t> read_bf16(const WeightsSource& s, const SourceTensor& t) {
  std::vector<uint16_t> v(size_t(t.numel()));
  s.read_as(t, DType::BFloat16, v.data(), v.size() * 2);
  return v;
}

}  // namespace

TEST(CkptInt8Weights, QuantizableTensorsAreTheDecodeLinears) {
  EXPECT_TRUE(int8_quantizable("decoder.layers.0.1.to_q.weight", {256, 256}));
  EXPECT_TRUE(int8_quantizable("decoder.layers.1.1.fn.glu.proj.weight", {2048, 256}));
  EXPECT_TRUE(int8_quantizable("fc_edges.weight", {256, 256}));
  EXPECT_TRUE(int8_quantizable("fc_edges_2.weight", {256, 256}));
  EXPECT_TRUE(int8_quantizable("head_coord3.4.weight", {128, 256}));
  EXPECT_FALSE(int8_quantizable("decoder.layers.0.0.gamma", {256}));          // a norm
  EXPECT_FALSE(int8_quantizable("decoder.layers.0.1.to_q.bias", {256}));      // 1-D
  EXPECT_FALSE(int8_quantizable("coord1_emb.weight", {128, 256}));            // an embedding table
  EXPECT_FALSE(int8_quantizable("pc_encoder.to_latent.proj.weight", {64, 128}));  // run once, not per step
  EXPECT_FALSE(int8_quantizable("pc_adapter.weight", {256, 64}));
  EXPECT_EQ(int8_scale_name("fc_edges.weight"), "fc_edges.weight_scale");
}

// Scales are max |row| / 127, every weight within half a step of its bf16 value, the row's
// largest at exactly +-127; dequantizing rounds the fp32 product once.
TEST(CkptInt8Weights, QuantizeThenDequantizeStaysWithinHalfAStep) {
  const int64_t out = 5, in = 37;
  std::vector<uint16_t> W(size_t(out * in));
  for (int64_t i = 0; i < out * in; ++i) W[size_t(i)] = float_to_bfloat16(float(std::sin(0.37 * double(i)) * (1 + i % 7)));
  for (int64_t i = 0; i < in; ++i) W[size_t(2 * in + i)] = 0;  // an all-zero row
  std::vector<int8_t> q(W.size());
  std::vector<float> scale(static_cast<size_t>(out));
  quantize_rows_int8(W.data(), out, in, q.data(), scale.data());
  std::vector<float> deq(W.size());
  std::vector<uint16_t> deq16(W.size());
  dequantize_rows_int8(q.data(), scale.data(), out, in, DType::Float32, deq.data());
  dequantize_rows_int8(q.data(), scale.data(), out, in, DType::BFloat16, deq16.data());
  EXPECT_EQ(scale[2], 1.f);
  for (int64_t r = 0; r < out; ++r) {
    int maxq = 0;
    for (int64_t i = 0; i < in; ++i) {
      const size_t k = size_t(r * in + i);
      maxq = std::max(maxq, std::abs(int(q[k])));
      EXPECT_LE(std::fabs(deq[k] - bfloat16_to_float(W[k])), 0.5f * scale[size_t(r)] * (1 + 1e-6f)) << r << "," << i;
      EXPECT_EQ(deq[k], float(q[k]) * scale[size_t(r)]);
      EXPECT_EQ(deq16[k], float_to_bfloat16(deq[k]));
    }
    EXPECT_EQ(maxq, r == 2 ? 0 : 127) << r;
  }
  EXPECT_THROW(dequantize_rows_int8(q.data(), scale.data(), out, in, DType::Int8, deq.data()), Error);
}

TEST(CkptInt8Weights, ConvertWritesInt8WeightsThatReadBackDequantized) {
  WeightsSource bf16 = WeightsSource::open(kBundled);
  for (const std::string ext : {"tmw", "safetensors"}) {
    SCOPED_TRACE(ext);
    const std::string out = ckpt_test::scratch("bundled_int8." + ext);
    auto [rc, log] = run_cli("convert-weights " + kBundled + " -o " + out + " --dtype int8");
    ASSERT_EQ(rc, 0) << log;
    WeightsSource q = WeightsSource::open(out);
    EXPECT_TRUE(q.has_int8_weights());
    EXPECT_EQ(q.config().at("dtype"), "int8");
    EXPECT_EQ(q.config().at("quantization").at("scale_suffix"), "_scale");
    // The scales are not model tensors: the layout is the reference's.
    EXPECT_NO_THROW(require_state_dict(q.named_shapes(), q.model_config(), out));
    ASSERT_EQ(q.tensors().size(), bf16.tensors().size());
    int quantized = 0;
    for (const auto& t : q.tensors()) {
      SCOPED_TRACE(t.name);
      const SourceTensor* orig = bf16.find(t.name);
      ASSERT_NE(orig, nullptr);
      const SourceTensor* sc = q.int8_scale(t);
      ASSERT_EQ(sc != nullptr, int8_quantizable(t.name, t.shape));
      if (!sc) {
        EXPECT_EQ(read_bf16(q, t), read_bf16(bf16, *orig));  // floats: bf16 as in the source
        continue;
      }
      ++quantized;
      EXPECT_EQ(t.dtype, DType::Int8);
      EXPECT_EQ(sc->shape, std::vector<int64_t>{t.shape[0]});
      // stored bytes: exactly the quantization of the source's bf16 weights
      const std::vector<uint16_t> w = read_bf16(bf16, *orig);
      std::vector<int8_t> want_q(w.size()), got_q(w.size());
      std::vector<float> want_s(size_t(t.shape[0])), got_s(want_s.size());
      quantize_rows_int8(w.data(), t.shape[0], t.shape[1], want_q.data(), want_s.data());
      q.read(t, got_q.data(), got_q.size());
      q.read(*sc, got_s.data(), got_s.size() * 4);
      EXPECT_EQ(got_q, want_q);
      EXPECT_EQ(got_s, want_s);
      // read_as dequantizes
      std::vector<uint16_t> want_deq(w.size());
      dequantize_rows_int8(want_q.data(), want_s.data(), t.shape[0], t.shape[1], DType::BFloat16, want_deq.data());
      EXPECT_EQ(read_bf16(q, t), want_deq);
    }
    EXPECT_EQ(quantized, 47);  // 6 layers x 6 linears + fc_edges, fc_edges_2 + 3 heads x 3
    // inspect-model names them; convert back to bf16 gives the dequantized weights, `keep`
    // copies the int8 file as it is.
    auto [rc2, js] = run_cli("inspect-model --json " + out);
    ASSERT_EQ(rc2, 0) << js;
    EXPECT_EQ(nlohmann::json::parse(js).at("int8_weight_tensors"), 47);
    const std::string back = ckpt_test::scratch("back_bf16." + ext), kept = ckpt_test::scratch("kept." + ext);
    ASSERT_EQ(run_cli("convert-weights " + out + " -o " + back + " --dtype bf16").first, 0);
    ASSERT_EQ(run_cli("convert-weights " + out + " -o " + kept).first, 0);
    WeightsSource b = WeightsSource::open(back), k = WeightsSource::open(kept);
    EXPECT_FALSE(b.has_int8_weights());
    EXPECT_TRUE(k.has_int8_weights());
    for (const auto& t : q.tensors()) {
      EXPECT_EQ(read_bf16(b, *b.find(t.name)), read_bf16(q, t)) << t.name;
      EXPECT_EQ(k.find(t.name)->dtype, t.dtype) << t.name;
    }
  }
}

TEST(CkptInt8Weights, RefusesAScaleOfTheWrongShapeOrDtype) {
  auto write = [](const std::string& path, DType scale_dtype, std::vector<int64_t> scale_shape) {
    SafetensorsWriter w(path, {{"fc_edges.weight", DType::Int8, {4, 8}}, {"fc_edges.weight_scale", scale_dtype, scale_shape}},
                        {});
    std::vector<unsigned char> q(32, 1), s(size_t(shape_numel(scale_shape) * dtype_size(scale_dtype)), 0);
    w.write_next(q.data(), q.size());
    w.write_next(s.data(), s.size());
    w.finish();
  };
  const std::string path = ckpt_test::scratch("bad_scale.safetensors");
  write(path, DType::Float32, {3});
  try {
    WeightsSource::open(path);
    FAIL() << "opened";
  } catch (const Error& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("fc_edges.weight_scale"), std::string::npos) << m;
    EXPECT_NE(m.find("expected float32 [4]"), std::string::npos) << m;
    EXPECT_EQ(m.find('\n'), std::string::npos) << m;
  }
  write(path, DType::BFloat16, {4});
  EXPECT_THROW(WeightsSource::open(path), Error);
  write(path, DType::Float32, {4});  // well formed: one int8 weight, dequantized on read
  WeightsSource ok = WeightsSource::open(path);
  ASSERT_EQ(ok.tensors().size(), 1u);
  std::vector<float> v(32, 1.f);
  ok.read_as(ok.tensors()[0], DType::Float32, v.data(), v.size() * 4);
  for (float x : v) EXPECT_EQ(x, 0.f);  // scales of 0
}

namespace {

// The bundled model as an int8 safetensors file, made once by the CLI.
const std::string& bundled_int8() {
  static const std::string path = [] {
    const std::string out = ckpt_test::scratch("hostile_int8.safetensors");
    auto [rc, log] = run_cli("convert-weights " + kBundled + " -o " + out + " --dtype int8");
    EXPECT_EQ(rc, 0) << log;
    return out;
  }();
  return path;
}

// The message of WeightsSource::open(path) followed by reading every tensor as bf16, or "".
std::string load_error(const std::string& path) {
  try {
    WeightsSource s = WeightsSource::open(path);
    for (const auto& t : s.tensors()) read_bf16(s, t);
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

// A copy of the real int8 file with tensor `name` left out (the rest rewritten as they are),
// or with one more tensor appended. [O(file)]
void rewrite(const std::string& from, const std::string& to, const std::string& drop) {
  const SafetensorsFile f = SafetensorsFile::open(from);
  std::vector<SafetensorsWriter::Spec> specs;
  for (const auto& t : f.tensors())
    if (t.name != drop) specs.push_back({t.name, t.dtype, t.shape});
  SafetensorsWriter w(to, specs, f.metadata());
  for (const auto& t : f.tensors()) {
    if (t.name == drop) continue;
    std::vector<unsigned char> b(t.bytes());
    f.read_tensor(t, b.data(), b.size());
    w.write_next(b.data(), b.size());
  }
  w.finish();
}

}  // namespace

// NaN, inf and negative scales in a real int8 file (row 3 of one decoder scale set by hand)
// used to load: the row's weights became NaN (or flipped) and decoding went on with them.
// Each is now one line naming the scale, its weight and the row.
TEST(CkptInt8Weights, NonFiniteOrNegativeScalesAreRefusedNamingTheTensor) {
  const std::string good = bundled_int8();
  ASSERT_EQ(load_error(good), "");
  const SafetensorsFile f = SafetensorsFile::open(good);
  const SafetensorsTensor* sc = nullptr;
  for (const auto& t : f.tensors())
    if (!sc && t.name.rfind("decoder.", 0) == 0 && t.name.size() > 6 && t.name.substr(t.name.size() - 6) == "_scale")
      sc = &t;
  ASSERT_NE(sc, nullptr);
  const std::string weight = sc->name.substr(0, sc->name.size() - 6);
  const std::string bytes = ckpt_test::slurp(good);
  for (float bad : {std::nanf(""), INFINITY, -0.5f}) {
    std::string b = bytes;
    const size_t at = 8 + f.header_bytes() + sc->begin + 3 * sizeof(float);
    std::memcpy(&b[at], &bad, sizeof bad);
    const std::string path = ckpt_test::scratch("bad_scale_value.safetensors");
    ckpt_test::spit(path, b);
    const std::string m = load_error(path);
    SCOPED_TRACE(m);
    EXPECT_NE(m.find("'" + sc->name + "' (the scale of int8 weights '" + weight + "')"), std::string::npos);
    EXPECT_NE(m.find("at row 3: a scale must be finite and >= 0"), std::string::npos);
    EXPECT_EQ(m.find('\n'), std::string::npos);
    // and through the CLI: exit 1, one line
    auto [rc, log] = run_cli("convert-weights " + path + " -o " + ckpt_test::scratch("nan_out.safetensors"));
    EXPECT_EQ(rc, 1) << log;
    EXPECT_NE(log.find(sc->name), std::string::npos) << log;
  }
}

// A real int8 file with one scale left out: its weight is a bare int8 tensor, which used to
// be "tensor X is int8, cannot load it as bf16"; now the message says which scale is missing.
TEST(CkptInt8Weights, AMissingScaleIsNamed) {
  const std::string path = ckpt_test::scratch("missing_scale.safetensors");
  rewrite(bundled_int8(), path, "fc_edges.weight_scale");
  const std::string m = load_error(path);
  EXPECT_NE(m.find("int8 weights 'fc_edges.weight' have no scale tensor 'fc_edges.weight_scale'"), std::string::npos) << m;
  EXPECT_EQ(m.find('\n'), std::string::npos) << m;
  auto [rc, log] = run_cli("convert-weights " + path + " -o " + ckpt_test::scratch("missing_out.tmw") + " --dtype bf16");
  EXPECT_EQ(rc, 1) << log;
  EXPECT_NE(log.find("fc_edges.weight_scale"), std::string::npos) << log;
}

// A safetensors header naming one weight twice, int8 (with its scale) and bf16: JSON keeps
// one of the two silently (nlohmann the last), so the file loaded the bf16 copy and the int8
// bytes fell into a "gap" that named another tensor. Now one line names the weight.
TEST(CkptInt8Weights, AWeightListedTwiceIsRefusedNamingIt) {
  const std::string real = bundled_int8();
  const SafetensorsFile f = SafetensorsFile::open(real);
  const SafetensorsTensor* w = f.find("fc_edges.weight");
  ASSERT_NE(w, nullptr);
  ASSERT_EQ(w->dtype, DType::Int8);
  const std::string bytes = ckpt_test::slurp(real);
  std::string header = bytes.substr(8, f.header_bytes());
  while (!header.empty() && header.back() == ' ') header.pop_back();
  ASSERT_EQ(header.back(), '}');
  const uint64_t data = bytes.size() - 8 - f.header_bytes();
  const uint64_t extra = uint64_t(w->numel()) * 2;  // its bf16 copy, appended after the data
  header.pop_back();
  header += ",\"fc_edges.weight\":{\"dtype\":\"BF16\",\"shape\":[" + std::to_string(w->shape[0]) + "," +
            std::to_string(w->shape[1]) + "],\"data_offsets\":[" + std::to_string(data) + "," +
            std::to_string(data + extra) + "]}}";
  std::string out;
  for (int i = 0; i < 8; ++i) out += char((header.size() >> (8 * i)) & 0xFF);
  out += header + bytes.substr(8 + f.header_bytes()) + std::string(extra, '\0');
  const std::string path = ckpt_test::scratch("twice.safetensors");
  ckpt_test::spit(path, out);
  const std::string m = load_error(path);
  EXPECT_NE(m.find("the header lists tensor 'fc_edges.weight' twice"), std::string::npos) << m;
  EXPECT_EQ(m.find('\n'), std::string::npos) << m;
  auto [rc, log] = run_cli("inspect-model " + path);
  EXPECT_EQ(rc, 1) << log;
  EXPECT_NE(log.find("'fc_edges.weight' twice"), std::string::npos) << log;
}
