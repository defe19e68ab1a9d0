// ModelConfig: presets, JSON, the one layout function and everything derived from it
// (parameter count, inference from shapes), on every preset and on odd configs whose
// attention width (heads x head_dim) differs from the decoder width.
#include <gtest/gtest.h>

#include <cmath>
#include <map>

#include "treemesh/util/dtype.hpp"
#include "treemesh/error.hpp"
#include "treemesh/model/model_config.hpp"

using namespace treemesh;

namespace {

std::map<std::string, std::vector<int64_t>> by_name(const std::vector<NamedShape>& v) {
  std::map<std::string, std::vector<int64_t>> m;
  for (const auto& e : v) m[e.name] = e.shape;
  return m;
}

// Valid configs other than the paper's: heads x head_dim below, equal to and above width.
std::vector<ModelConfig> odd_configs() {
  std::vector<ModelConfig> out;
  ModelConfig a = model_preset("paper-7bit");  // model_structure_test's config: 16 heads of 8
  a.width = 64; a.head_dim = 8;                // I = 128 > D = 64
  a.point_width = 32; a.latent_queries = 16; a.latent_dim = 8;
  out.push_back(a);
  ModelConfig b = a;
  b.width = 96; b.heads = 3; b.head_dim = 16;  // I = 48 < D = 96
  b.depth = 3; b.quant_bits = 5;
  out.push_back(b);
  ModelConfig c = a;
  c.heads = 1; c.head_dim = 40;  // I = 40: not a multiple of 64
  c.quant_bits = 10;
  out.push_back(c);
  return out;
}

}  // namespace

TEST(ModelConfigLayout, AttentionWidthIsHeadsTimesHeadDim) {
  const ModelConfig c = odd_configs()[0];
  auto m = by_name(expected_state_dict(c));
  EXPECT_EQ(m.at("decoder.layers.0.1.to_q.weight"), (std::vector<int64_t>{128, 64}));
  EXPECT_EQ(m.at("decoder.layers.0.1.to_v.weight"), (std::vector<int64_t>{128, 64}));
  EXPECT_EQ(m.at("decoder.layers.0.1.to_out.weight"), (std::vector<int64_t>{64, 128}));
  // The count the module builds for this config (measured by model_structure_test): with
  // D x D attention matrices it would be 1,696,938.
  EXPECT_EQ(parameter_count(c), 2090154);
}

TEST(ModelConfigLayout, ParameterCountIsTheSumOverTheLayout) {
  std::vector<ModelConfig> all = odd_configs();
  for (const auto& n : model_preset_names()) all.push_back(model_preset(n));
  for (const auto& c : all) {
    int64_t n = 0, buffers = 0;
    for (const auto& e : expected_state_dict(c)) {
      if (e.buffer) {
        ++buffers;
        EXPECT_EQ(e.name, kPointEmbedBasisKey);
      } else {
        n += shape_numel(e.shape);
      }
    }
    EXPECT_EQ(buffers, 1);
    EXPECT_EQ(n, parameter_count(c)) << describe(c);
    EXPECT_EQ(expected_state_dict(c).size(), size_t(51 + 10 * c.depth)) << describe(c);
  }
  EXPECT_EQ(expected_state_dict(model_preset("paper-7bit")).size(), 291u);
}

TEST(ModelConfigLayout, InferenceRecoversEveryShapeVisibleSize) {
  std::vector<ModelConfig> all = odd_configs();
  for (const auto& n : model_preset_names()) all.push_back(model_preset(n));
  for (const ModelConfig& c : all) {
    const auto shapes = expected_state_dict(c);
    ModelConfig got = infer_model_config(shapes, c.heads);
    got.input_points = c.input_points;  // not in the shapes
    got.max_seq_len = c.max_seq_len;
    EXPECT_EQ(got, c) << describe(c) << " inferred as " << describe(got);
    // without the hint: heads of 64 where 64 divides the attention width, else one head
    const ModelConfig plain = infer_model_config(shapes);
    EXPECT_EQ(plain.inner_width(), c.inner_width());
    EXPECT_EQ(plain.head_dim, c.inner_width() % 64 == 0 ? 64 : c.inner_width());
  }
  // A hint that does not divide the attention width is ignored.
  EXPECT_EQ(infer_model_config(expected_state_dict(model_preset("paper-7bit")), 3).heads, 16);
}

TEST(ModelConfigLayout, RefusesSizesNoStateDictCanHave) {
  ModelConfig c = model_preset("tiny");
  c.heads = 0;
  EXPECT_THROW(expected_state_dict(c), Error);
  c = model_preset("tiny");
  c.quant_bits = 17;
  EXPECT_THROW(parameter_count(c), Error);
}

TEST(ModelConfigBasis, IsBlockDiagonalPowersOfTwoPiInFloat32) {
  const std::vector<float> b = point_embed_basis();
  ASSERT_EQ(b.size(), 72u);
  for (int a = 0; a < 3; ++a)
    for (int j = 0; j < 24; ++j) {
      const float want = (j / 8 == a) ? float(M_PI) * float(1 << (j % 8)) : 0.f;
      EXPECT_EQ(b[a * 24 + j], want) << a << "," << j;
    }
  EXPECT_FLOAT_EQ(b[7], 402.12387f);  // the entry bf16 stores as 402.0
  EXPECT_EQ(bfloat16_to_float(float_to_bfloat16(b[7])), 402.0f);
}

TEST(ModelConfigJson, RoundTripAndErrors) {
  std::vector<ModelConfig> all = odd_configs();
  for (const auto& n : model_preset_names()) all.push_back(model_preset(n));
  for (const auto& c : all) EXPECT_EQ(config_from_json(config_to_json(c), "t"), c) << describe(c);
  EXPECT_THROW(model_preset("huge"), Error);
  EXPECT_THROW(config_from_json("[1,2]", "x.json"), Error);
  EXPECT_THROW(config_from_json("{\"width\": \"big\"}", "x.json"), Error);
  EXPECT_THROW(config_from_json("{\"width\": 1.5}", "x.json"), Error);
  EXPECT_THROW(config_from_json("{\"quant_bits\": 4294967297}", "x.json"), Error);
  EXPECT_THROW(config_from_json("{\"quant_bits\": 0}", "x.json"), Error);
  EXPECT_THROW(config_from_json("{\"heads\": -4}", "x.json"), Error);
  // The up axis: "y" or "z", Z when absent (configs written before it was recorded).
  EXPECT_EQ(config_from_json("{}", "x.json").up, UpAxis::Z);
  EXPECT_EQ(config_from_json("{\"up\": \"y\"}", "x.json").up, UpAxis::Y);
  EXPECT_THROW(config_from_json("{\"up\": \"x\"}", "x.json"), Error);
  EXPECT_THROW(config_from_json("{\"up\": 1}", "x.json"), Error);
  // A layout may have 3-bit heads (the Python fixture does); a runnable model may not.
  const ModelConfig three = config_from_json("{\"quant_bits\": 3}", "x.json");
  EXPECT_THROW(three.validate(), Error);
  try {
    config_from_json("{\"depth\": 0}", "x.json");
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("x.json"), std::string::npos);
    EXPECT_NE(std::string(e.what()).find("depth"), std::string::npos);
  }
  for (const auto& n : model_preset_names()) EXPECT_NO_THROW(model_preset(n).validate()) << n;
}

// The decoder's linear FLOPs are 2 per weight per position (every decoder weight matrix is
// applied once to each of the M + N positions): checked against the layout's own shapes.
TEST(ModelConfigFlops, DecoderLinearMatchesTheLayoutsWeights) {
  for (const std::string& name : model_preset_names()) {
    ModelConfig c = model_preset(name);
    double weights = 0;
    for (auto& e : expected_state_dict(c))
      if (e.name.rfind("decoder.layers.", 0) == 0 && e.shape.size() == 2) weights += double(e.shape[0] * e.shape[1]);
    const int64_t n = 300;
    ForwardFlops f = forward_flops(c, n);
    EXPECT_NEAR(f.decoder_linear, 2.0 * weights * double(c.latent_queries + n), 1e-6 * f.decoder_linear) << name;
    // attention pairs: M^2 + n M + n (n + 1) / 2, each a score and a weighted sum of I values
    const double M = double(c.latent_queries), pairs = M * M + n * M + n * (n + 1) / 2.0;
    EXPECT_NEAR(f.decoder_attention, 4.0 * double(c.depth) * pairs * double(c.inner_width()), 1.0) << name;
    EXPECT_GT(f.encoder, 0);
    EXPECT_GT(forward_flops(c, 2 * n).total(), f.total());
  }
  // small-cpu keeps small's weights: only the prefix and the cloud shrink
  EXPECT_EQ(parameter_count(model_preset("small-cpu")) + (512 - 128) * 128, parameter_count(model_preset("small")));
}
