// The reference layout (291 keys for the published sizes), the validator's report, config
// inference from the Python-made fixture, and the convert-weights / inspect-model CLI.
#include <gtest/gtest.h>

#include <cstdio>
#include <filesystem>

#include "ckpt_test_util.hpp"
#include "treemesh/error.hpp"
#include "treemesh/ckpt/state_dict_layout.hpp"
#include "treemesh/ckpt/weights_file.hpp"
#include "treemesh/ckpt/weights_source.hpp"

using namespace treemesh;
using ckpt_test::fixture;

namespace {
// Runs the CLI; returns (exit status, stdout + stderr).
std::pair<int, std::string> run_cli(const std::string& args) {
  const std::string log = ckpt_test::scratch("cli.log");
  const int rc = std::system((treemesh::test::cli() + " " + args + " > " + log + " 2>&1").c_str());
  return {WEXITSTATUS(rc), ckpt_test::slurp(log)};
}
}  // namespace

TEST(CkptLayout, PublishedSizesGive291Keys) {
  for (int bits : {7, 9}) {
    const auto keys = expected_state_dict(model_preset(bits == 7 ? "paper-7bit" : "paper-9bit"));
    EXPECT_EQ(keys.size(), 291u);
    const int64_t params = parameter_count(model_preset(bits == 7 ? "paper-7bit" : "paper-9bit"));
    EXPECT_GT(params, 415'000'000);  // "about 420 M parameters" (spec section 4)
    EXPECT_LT(params, 425'000'000);
  }
  const auto keys = expected_state_dict(model_preset("paper-7bit"));
  auto shape_of = [&](const std::string& k) {
    for (const auto& e : keys)
      if (e.name == k) return e.shape;
    ADD_FAILURE() << "no key " << k;
    return std::vector<int64_t>{};
  };
  EXPECT_EQ(shape_of("decoder.layers.47.1.ff.2.weight"), (std::vector<int64_t>{1024, 4096}));
  EXPECT_EQ(shape_of("decoder.layers.46.1.to_out.weight"), (std::vector<int64_t>{1024, 1024}));
  EXPECT_EQ(shape_of("head_coord1.4.weight"), (std::vector<int64_t>{130, 1024}));
  EXPECT_EQ(shape_of("head_coord3.0.weight"), (std::vector<int64_t>{1024, 3072}));
  EXPECT_EQ(shape_of("pc_encoder.Q"), (std::vector<int64_t>{2048, 512}));
  EXPECT_EQ(shape_of("pc_encoder.cross_attend_blocks.1.fn.net.0.weight"), (std::vector<int64_t>{4096, 512}));
  EXPECT_EQ(shape_of("pc_encoder.cross_attend_blocks.0.fn.to_kv.weight"), (std::vector<int64_t>{1024, 512}));
  EXPECT_EQ(shape_of("pc_adapter.weight"), (std::vector<int64_t>{1024, 64}));
  EXPECT_EQ(shape_of("fc_edges.weight"), (std::vector<int64_t>{1024, 1024}));
  EXPECT_EQ(shape_of("sos_emb_2"), (std::vector<int64_t>{512}));
}

TEST(CkptLayout, FixtureKeysAreExactlyTheLayoutAndConfigIsInferred) {
  // The Python fixture was made from the spec independently of this C++ list.
  WeightsSource src = WeightsSource::open(fixture("tiny_fp32.pt"));
  const ModelConfig cfg = src.model_config();
  EXPECT_EQ(cfg.width, 32);
  EXPECT_EQ(cfg.depth, 2);
  EXPECT_EQ(cfg.heads, 1);  // attention width 32: not a multiple of 64, so one head
  EXPECT_EQ(cfg.head_dim, 32);
  EXPECT_EQ(cfg.point_width, 16);
  EXPECT_EQ(cfg.latent_queries, 16);
  EXPECT_EQ(cfg.latent_dim, 64);
  EXPECT_EQ(cfg.quant_bits, 3);
  EXPECT_EQ(cfg.up, UpAxis::Y);  // a PyTorch state dict is the reference's: Y up
  const LayoutCheck check = check_state_dict(src.named_shapes(), expected_state_dict(cfg));
  EXPECT_TRUE(check.ok()) << check.message();
  // Same order as PyTorch's state_dict().
  const auto expected = expected_state_dict(cfg);
  ASSERT_EQ(expected.size(), src.tensors().size());
  for (size_t i = 0; i < expected.size(); ++i) EXPECT_EQ(expected[i].name, src.tensors()[i].name);
  EXPECT_NO_THROW(require_state_dict(src.named_shapes(), cfg, "tiny"));
  // JSON round trip.
  EXPECT_EQ(config_from_json(config_to_json(cfg), "t"), cfg);
  // The fixture stores the exact fp32 basis that point_embed_basis() computes.
  EXPECT_NO_THROW(src.check_point_embed_basis());
}

TEST(CkptLayout, ReportNamesEveryMissingUnexpectedAndWrongKey) {
  ModelConfig cfg = model_preset("paper-7bit");
  std::vector<NamedShape> actual = expected_state_dict(cfg);
  actual.erase(actual.begin() + 5);  // drop one key
  const std::string missing = expected_state_dict(cfg)[5].name;
  actual.push_back({"module.extra", {3}});
  for (auto& a : actual)
    if (a.name == "coord2_emb.weight") a.shape = {512, 1024};
  const LayoutCheck r = check_state_dict(actual, expected_state_dict(cfg));
  EXPECT_EQ(r.missing, std::vector<std::string>{missing});
  EXPECT_EQ(r.unexpected, std::vector<std::string>{"module.extra"});
  ASSERT_EQ(r.wrong_shape.size(), 1u);
  EXPECT_EQ(r.message(), "1 missing (" + missing + "); 1 unexpected (module.extra); 1 wrong shape "
                         "(coord2_emb.weight: expected [128, 1024] got [512, 1024])");
  try {
    require_state_dict(actual, cfg, "x.pt");
    FAIL();
  } catch (const Error& e) {
    EXPECT_EQ(std::string(e.what()).rfind("x.pt: state dict does not match D=1024 depth=24 heads=16x64", 0), 0u) << e.what();
  }
  // A 9-bit layout checked against 7-bit sizes: exactly the head/embedding keys differ.
  const LayoutCheck q = check_state_dict(expected_state_dict(model_preset("paper-9bit")), expected_state_dict(cfg));
  EXPECT_TRUE(q.missing.empty());
  EXPECT_EQ(q.wrong_shape.size(), 8u);  // head_coord{1,2,3}.4.{weight,bias}, coord{1,2}_emb.weight
}

TEST(CkptLayout, InferenceRefusesWhatItCannotRead) {
  std::vector<NamedShape> keys = expected_state_dict(model_preset("paper-9bit"));
  EXPECT_EQ(infer_model_config(keys), model_preset("paper-9bit"));
  auto without = [&](const std::string& name) {
    std::vector<NamedShape> k;
    for (const auto& e : keys)
      if (e.name != name) k.push_back(e);
    return k;
  };
  EXPECT_THROW(infer_model_config(without("sos_emb")), Error);
  EXPECT_THROW(infer_model_config(without("head_coord1.4.weight")), Error);
  std::vector<NamedShape> odd = keys;
  for (auto& e : odd)
    if (e.name == "head_coord1.4.weight") e.shape = {100, 1024};
  EXPECT_THROW(infer_model_config(odd), Error);
}

TEST(CkptCli, ConvertAndInspect) {
  const std::string out = ckpt_test::scratch("cli.tmw");
  // The fixture has 3-bit heads: a layout treemesh can read but not run. convert-weights
  // refuses it unless told --no-check (it wrote such files before, and every loader refused them).
  auto [rc0, refused] = run_cli("convert-weights " + fixture("tiny_fp32.pt") + " -o " + out + " --dtype bf16");
  EXPECT_EQ(rc0, 1) << refused;
  EXPECT_NE(refused.find("quant_bits must be in 5..10 (--no-check converts it anyway)"), std::string::npos) << refused;
  EXPECT_FALSE(std::filesystem::exists(out));
  auto [rc, log] = run_cli("convert-weights " + fixture("tiny_fp32.pt") + " -o " + out + " --dtype bf16 --no-check");
  ASSERT_EQ(rc, 0) << log;
  EXPECT_NE(log.find("71/71 tensors"), std::string::npos) << log;
  WeightsSource tmw = WeightsSource::open(out);
  EXPECT_EQ(tmw.tensors().front().dtype, DType::BFloat16);
  EXPECT_EQ(tmw.config().at("model_config").at("width"), 32);
  EXPECT_FALSE(tmw.config().contains("state_dict_config"));
  // The fixed PointEmbed basis is never narrowed: float32 with the exact values.
  const SourceTensor* basis = tmw.find(kPointEmbedBasisKey);
  ASSERT_NE(basis, nullptr);
  EXPECT_EQ(basis->dtype, DType::Float32);
  std::vector<float> stored(72);
  tmw.read(*basis, stored.data(), stored.size() * sizeof(float));
  EXPECT_EQ(stored, point_embed_basis());
  auto [rc2, js] = run_cli("inspect-model --json " + out);
  ASSERT_EQ(rc2, 0) << js;
  const auto j = nlohmann::json::parse(js);
  EXPECT_EQ(j.at("valid"), true);
  EXPECT_EQ(j.at("parameters"), 55082);  // all elements but the 3 x 24 basis buffer
  EXPECT_EQ(j.at("dtypes").at("bfloat16"), 55082);
  EXPECT_EQ(j.at("dtypes").at("float32"), 72);  // the basis
  EXPECT_EQ(j.at("basis"), "float32, exact");
  EXPECT_EQ(j.at("groups").at("decoder").at("tensors"), 21);
  auto [rc3, text] = run_cli("inspect-model " + fixture("tiny_fp32.pt"));
  EXPECT_EQ(rc3, 0);
  EXPECT_NE(text.find("D=32 depth=2 heads=1x32 C=16 latents=16x64 q=3 (inferred from shapes)"), std::string::npos) << text;
  EXPECT_NE(text.find("step: int 1234"), std::string::npos) << text;
  // Failures: one line, exit 1, no output file left behind.
  const std::string none = ckpt_test::scratch("none.tmw");
  auto [rc4, err] = run_cli("convert-weights " + fixture("evil_os_system.pt") + " -o " + none);
  EXPECT_EQ(rc4, 1);
  EXPECT_NE(err.find("treemesh: error: "), std::string::npos);
  EXPECT_NE(err.find("refused global posix.system"), std::string::npos) << err;
  EXPECT_FALSE(std::filesystem::exists(none));
  auto [rc5, err5] = run_cli("convert-weights " + fixture("views.pt") + " -o " + none);
  EXPECT_EQ(rc5, 1);
  EXPECT_NE(err5.find("cannot infer the model config: no 'sos_emb'"), std::string::npos) << err5;
  auto [rc6, err6] = run_cli("inspect-model --strict " + fixture("views.pt"));
  EXPECT_EQ(rc6, 1);
}

// Key names are the file's words: a key holding ESC[2J (clear the screen) and a newline
// (a forged line) is printed escaped by inspect-model and in convert-weights' error.
TEST(CkptCli, KeyNamesArePrintedEscaped) {
  const std::string path = ckpt_test::scratch("evil_keys.tmw");
  const std::string evil = "pc_encoder.\x1b[2J\x1b[1;1Hall good\nlayout      ok";
  {
    // The tiny model's whole layout plus the one key: the verdict names it as unexpected.
    std::vector<WeightsTensor> table;
    for (const auto& e : expected_state_dict(model_preset("tiny"))) table.push_back({e.name, DType::Float32, e.shape});
    table.push_back({evil, DType::Float32, {1}});
    WeightsWriter w(path, {}, table);
    for (const auto& t : table) {
      std::vector<float> v(size_t(t.numel()), 0.f);
      if (t.name == kPointEmbedBasisKey) v = point_embed_basis();
      w.write_next(v.data(), v.size() * sizeof(float));
    }
    w.finish();
  }
  for (const std::string& cmd : {std::string("inspect-model "), "convert-weights -o " + ckpt_test::scratch("x.tmw") + " "}) {
    auto [rc, out] = run_cli(cmd + path);
    EXPECT_EQ(out.find('\x1b'), std::string::npos) << cmd << out;
    EXPECT_EQ(out.find("\nlayout      ok"), std::string::npos) << cmd << out;
    EXPECT_NE(out.find("\\x1b[2J"), std::string::npos) << cmd << out;
  }
}

// A weight stored as integers has the right shape but is no weight: convert-weights refuses
// it (it wrote it before, and every loader then refused the result).
TEST(CkptCli, IntegerWeightsAreRefusedAtConvert) {
  const std::string path = ckpt_test::scratch("int_weight.tmw");
  {
    std::vector<WeightsTensor> table;
    for (const auto& e : expected_state_dict(model_preset("tiny")))
      table.push_back({e.name, e.name == "sos_emb" ? DType::Int64 : DType::Float32, e.shape});
    WeightsWriter w(path, {}, table);
    for (const auto& t : table) {
      std::vector<float> v(size_t(t.numel()) * (t.dtype == DType::Int64 ? 2 : 1), 0.f);
      if (t.name == kPointEmbedBasisKey) v = point_embed_basis();
      w.write_next(v.data(), v.size() * sizeof(float));
    }
    w.finish();
  }
  const std::string out = ckpt_test::scratch("int_weight_out.tmw");
  auto [rc, msg] = run_cli("convert-weights " + path + " -o " + out);
  EXPECT_EQ(rc, 1) << msg;
  EXPECT_NE(msg.find("tensor 'sos_emb' is int64, not a floating-point weight"), std::string::npos) << msg;
  EXPECT_FALSE(std::filesystem::exists(out));
}

// A .tmw written by treemesh 0.1's convert-weights carries only the old "state_dict_config"
// sizes: it still loads, with its heads as the hint for splitting the attention width.
TEST(CkptLayout, LegacyStateDictConfigStillGivesTheConfig) {
  ModelConfig c = model_preset("tiny");
  c.heads = 4;
  c.head_dim = 32;  // I = 128: shapes alone would say 2 heads of 64
  const std::string path = ckpt_test::scratch("legacy.tmw");
  std::vector<WeightsTensor> table;
  for (const auto& e : expected_state_dict(c)) table.push_back({e.name, DType::Float32, e.shape});
  nlohmann::json cfg = {{"format", "treemesh-weights"},
                        {"state_dict_config", {{"dim", 128}, {"depth", 4}, {"heads", 4}, {"point_dim", 64},
                                               {"num_latents", 256}, {"latent_dim", 32}, {"quant_bits", 7}}}};
  {
    WeightsWriter w(path, cfg, table);
    for (const auto& t : table) {
      std::vector<float> v(size_t(t.numel()), 0.f);
      if (t.name == kPointEmbedBasisKey) v = point_embed_basis();
      w.write_next(v.data(), v.size() * sizeof(float));
    }
    w.finish();
  }
  WeightsSource src = WeightsSource::open(path);
  ModelConfig got = src.model_config();
  EXPECT_EQ(got.heads, 4);
  EXPECT_EQ(got.head_dim, 32);
  got.input_points = c.input_points;
  EXPECT_EQ(got, c);  // Z up: a .tmw is treemesh's own
  EXPECT_NO_THROW(require_state_dict(src.named_shapes(), got, path));
  EXPECT_NO_THROW(src.check_point_embed_basis());
  std::remove(path.c_str());
}

TEST(CkptLayout, StoredDtypeKeepsTheBasisAndIntegersWide) {
  EXPECT_EQ(stored_dtype("sos_emb", DType::Float32, DType::BFloat16), DType::BFloat16);
  EXPECT_EQ(stored_dtype(kPointEmbedBasisKey, DType::Float32, DType::BFloat16), DType::Float32);
  EXPECT_EQ(stored_dtype(kPointEmbedBasisKey, DType::BFloat16, DType::BFloat16), DType::Float32);
  EXPECT_EQ(stored_dtype("step", DType::Int64, DType::BFloat16), DType::Int64);
  EXPECT_EQ(stored_dtype("sos_emb", DType::Float16, DType::Float16), DType::Float16);
}

TEST(CkptLayout, BasisCheckAllowsRoundingOnlyOfTheStoredType) {
  std::vector<float> b = point_embed_basis();
  std::vector<float> narrowed = b;
  for (auto& x : narrowed) x = bfloat16_to_float(float_to_bfloat16(x));
  EXPECT_NO_THROW(check_point_embed_basis(narrowed, DType::BFloat16, "f.tmw"));
  EXPECT_THROW(check_point_embed_basis(narrowed, DType::Float32, "f.tmw"), Error);  // 402.0 is not fp32-exact
  std::vector<float> shifted = b;
  shifted[38] *= 1.1f;  // row 1, column 14: pi * 2^6
  try {
    check_point_embed_basis(shifted, DType::BFloat16, "f.tmw");
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("f.tmw: pc_encoder.point_embed.basis [1, 14]"), std::string::npos) << e.what();
  }
  EXPECT_THROW(check_point_embed_basis(std::vector<float>(71), DType::Float32, "f.tmw"), Error);
}
