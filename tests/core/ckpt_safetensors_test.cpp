// safetensors: the layout treemesh writes checked against the format's published
// description (parsed here by hand, not by treemesh's reader), round trips through
// convert-weights and WeightsSource, and refusal of truncated, lying and overlapping
// headers with one line naming the problem.
#include <gtest/gtest.h>

#include <cstring>
#include <filesystem>

#include "ckpt_test_util.hpp"
#include "treemesh/ckpt/safetensors_file.hpp"
#include "treemesh/ckpt/state_dict_layout.hpp"
#include "treemesh/ckpt/weights_source.hpp"
#include "treemesh/error.hpp"
#include "treemesh/util/safetensors_writer.hpp"

using namespace treemesh;
using ckpt_test::fixture;

namespace {

std::pair<int, std::string> run_cli(const std::string& args) {
  const std::string log = ckpt_test::scratch("st_cli.log");
  const int rc = std::system((treemesh::test::cli() + " " + args + " > " + log + " 2>&1").c_str());
  return {WEXITSTATUS(rc), ckpt_test::slurp(log)};
}

// The message of opening `bytes` as safetensors (through WeightsSource, as the loaders
// do), "" when it opens and every tensor reads.
std::string error_of(const std::string& bytes) {
  const std::string path = ckpt_test::scratch("hostile.safetensors");
  ckpt_test::spit(path, bytes);
  try {
    WeightsSource s = WeightsSource::open(path);
    for (const auto& t : s.tensors()) {
      std::vector<unsigned char> buf(t.bytes());
      s.read(t, buf.data(), buf.size());
    }
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

// A file from a header text and a data block, the length field computed. [O(bytes)]
std::string file_of(const std::string& header, const std::string& data) {
  std::string out(8, '\0');
  const uint64_t n = header.size();
  std::memcpy(out.data(), &n, 8);
  return out + header + data;
}

uint64_t u64_at(const std::string& s, size_t at) {
  uint64_t v = 0;
  for (int i = 7; i >= 0; --i) v = (v << 8) | static_cast<unsigned char>(s[at + size_t(i)]);
  return v;
}

}  // namespace

// convert-weights -o X.safetensors: the published layout (8-byte little-endian length, a
// JSON object starting with '{', space padding, offsets relative to the data that tile it
// exactly, string metadata), the .pt's bytes unchanged, and the config back from
// __metadata__ so that the file loads without flags.
TEST(CkptSafetensors, ConvertWritesThePublishedLayout) {
  const std::string out = ckpt_test::scratch("tiny.safetensors");
  auto [rc, log] = run_cli("convert-weights " + fixture("tiny_fp32.pt") + " -o " + out + " --no-check");
  ASSERT_EQ(rc, 0) << log;
  const std::string bytes = ckpt_test::slurp(out);
  ASSERT_GT(bytes.size(), 8u);
  const uint64_t n = u64_at(bytes, 0);
  ASSERT_LE(8 + n, bytes.size());
  EXPECT_EQ((8 + n) % 8, 0u) << "data should start 8-aligned";
  const std::string header = bytes.substr(8, n);
  EXPECT_EQ(header.front(), '{');
  EXPECT_EQ(header.find_last_not_of(' ') + 1, header.find_last_of('}') + 1) << "only spaces pad the header";
  const auto j = nlohmann::json::parse(header);
  ASSERT_TRUE(j.contains("__metadata__"));
  for (const auto& [k, v] : j["__metadata__"].items()) EXPECT_TRUE(v.is_string()) << k;
  EXPECT_EQ(j["__metadata__"]["format"], "pt");
  const auto cfg = nlohmann::json::parse(j["__metadata__"]["treemesh_config"].get<std::string>());
  EXPECT_EQ(cfg.at("model_config").at("width"), 32);
  // Every tensor of the .pt, with its bytes at data_offsets; together they tile the data.
  WeightsSource pt = WeightsSource::open(fixture("tiny_fp32.pt"));
  ASSERT_EQ(j.size(), pt.tensors().size() + 1);
  const uint64_t data = 8 + n;
  std::vector<std::pair<uint64_t, uint64_t>> ranges;
  for (const auto& t : pt.tensors()) {
    SCOPED_TRACE(t.name);
    ASSERT_TRUE(j.contains(t.name));
    const auto& e = j[t.name];
    EXPECT_EQ(e.size(), 3u);
    EXPECT_EQ(e.at("dtype"), "F32");
    EXPECT_EQ(e.at("shape").get<std::vector<int64_t>>(), t.shape);
    const uint64_t b = e.at("data_offsets")[0], en = e.at("data_offsets")[1];
    ASSERT_EQ(en - b, t.bytes());
    std::string want(t.bytes(), '\0');
    pt.read(t, want.data(), want.size());
    EXPECT_EQ(bytes.substr(data + b, en - b), want);
    ranges.push_back({b, en});
  }
  std::sort(ranges.begin(), ranges.end());
  uint64_t at = 0;
  for (auto [b, en] : ranges) {
    EXPECT_EQ(b, at);
    at = en;
  }
  EXPECT_EQ(data + at, bytes.size());

  // Loads through WeightsSource with the stored config, and inspect-model reads it.
  WeightsSource st = WeightsSource::open(out);
  EXPECT_EQ(st.format(), WeightsFormat::Safetensors);
  EXPECT_STREQ(st.format_name(), "safetensors");
  EXPECT_EQ(st.config().at("source_format"), "pytorch-zip");
  EXPECT_EQ(st.model_config().width, 32);
  auto [rc2, js] = run_cli("inspect-model --json " + out);
  ASSERT_EQ(rc2, 0) << js;
  const auto ij = nlohmann::json::parse(js);
  EXPECT_EQ(ij.at("format"), "safetensors");
  EXPECT_EQ(ij.at("parameters"), 55082);
  EXPECT_EQ(ij.at("elements"), 55082 + 72);
  EXPECT_EQ(ij.at("config_source"), "stored");
  // And back: safetensors -> .tmw -> safetensors gives the same file.
  const std::string tmw = ckpt_test::scratch("back.tmw"), again = ckpt_test::scratch("again.safetensors");
  ASSERT_EQ(run_cli("convert-weights " + out + " -o " + tmw + " --no-check").first, 0);
  ASSERT_EQ(run_cli("convert-weights " + tmw + " -o " + again + " --no-check").first, 0);
  WeightsSource st2 = WeightsSource::open(again);
  ASSERT_EQ(st2.tensors().size(), st.tensors().size());
  for (size_t i = 0; i < st.tensors().size(); ++i) {
    std::string a(st.tensors()[i].bytes(), '\0'), b(st2.tensors()[i].bytes(), '\0');
    st.read(st.tensors()[i], a.data(), a.size());
    st2.read(st2.tensors()[i], b.data(), b.size());
    EXPECT_EQ(a, b) << st.tensors()[i].name;
  }
}

// A safetensors file without treemesh's metadata (the reference's weights re-saved for the
// hub) is read like a .pt: config inferred from the shapes, Y up.
TEST(CkptSafetensors, ForeignFileInfersItsConfig) {
  WeightsSource pt = WeightsSource::open(fixture("tiny_fp16.pt"));
  std::vector<SafetensorsEntry> entries;
  for (const auto& t : pt.tensors()) {
    SafetensorsEntry e{t.name, t.dtype, t.shape, std::string(t.bytes(), '\0')};
    pt.read(t, e.bytes.data(), e.bytes.size());
    entries.push_back(std::move(e));
  }
  const std::string path = ckpt_test::scratch("foreign.safetensors");
  ckpt_test::spit(path, encode_safetensors(entries));
  WeightsSource st = WeightsSource::open(path);
  EXPECT_TRUE(st.config().empty());
  const ModelConfig a = pt.model_config(), b = st.model_config();
  EXPECT_EQ(config_to_json(a), config_to_json(b));
  EXPECT_EQ(b.up, UpAxis::Y);
  EXPECT_EQ(st.find("sos_emb")->dtype, DType::Float16);
}

// Hostile files: every one refused with a message naming the problem; nothing read out of
// bounds and no allocation sized by a header number before it is checked.
TEST(CkptSafetensors, RefusesTruncatedLyingAndOverlappingHeaders) {
  const std::string good_header = R"({"a":{"dtype":"F32","shape":[2],"data_offsets":[0,8]},"b":{"dtype":"U8","shape":[4],"data_offsets":[8,12]}})";
  const std::string data = "AAAABBBBcccc";
  ASSERT_EQ(error_of(file_of(good_header, data)), "");
  const std::string good = file_of(good_header, data);
  // Every truncation fails (a shorter file is never silently accepted).
  for (size_t cut = 0; cut < good.size(); ++cut) EXPECT_NE(error_of(good.substr(0, cut)), "") << "cut at " << cut;
  EXPECT_NE(error_of(good.substr(0, good.size() - 1)).find("truncated: tensor 'b' ends at byte 12 of the data, the file holds 11"),
            std::string::npos);
  // The length field lies: more than the file, or beyond the cap (no 2^60-byte allocation).
  std::string lying = good;
  const uint64_t huge = uint64_t{1} << 60;
  std::memcpy(lying.data(), &huge, 8);
  EXPECT_NE(error_of(lying).find("not a weights file"), std::string::npos) << error_of(lying);
  EXPECT_NE(std::string(
                [&] {
                  ckpt_test::spit(ckpt_test::scratch("lying.safetensors"), lying);
                  try {
                    SafetensorsFile::open(ckpt_test::scratch("lying.safetensors"));
                  } catch (const Error& e) {
                    return std::string(e.what());
                  }
                  return std::string();
                }())
                .find("over the 100 MiB limit"),
            std::string::npos);
  std::string longer = good;
  const uint64_t more = good_header.size() + 100;
  std::memcpy(longer.data(), &more, 8);
  EXPECT_NE(error_of(longer).find("truncated: the header claims"), std::string::npos) << error_of(longer);

  struct Case {
    std::string header, data, message;
  };
  const std::vector<Case> cases = {
      {R"({"a":{"dtype":"F32","shape":[2],"data_offsets":[0,8]},"b":{"dtype":"U8","shape":[4],"data_offsets":[4,8]}})", "AAAABBBB",
       "tensor 'b' (bytes 4..8) overlaps the tensor before it"},
      {R"({"a":{"dtype":"F32","shape":[2],"data_offsets":[0,8]},"b":{"dtype":"U8","shape":[4],"data_offsets":[12,16]}})",
       "AAAABBBBccccdddd", "bytes 8..12 of the data belong to no tensor"},
      {R"({"a":{"dtype":"F32","shape":[2],"data_offsets":[0,8]}})", "AAAABBBBextra", "5 bytes after the last tensor"},
      {R"({"a":{"dtype":"F32","shape":[3],"data_offsets":[0,8]}})", "AAAABBBB", "needs 12 bytes, its data_offsets give 8"},
      {R"({"a":{"dtype":"F32","shape":[4611686018427387904,4],"data_offsets":[0,8]}})", "AAAABBBB", "has more than 2^63 elements"},
      {R"({"a":{"dtype":"F32","shape":[-2],"data_offsets":[0,8]}})", "AAAABBBB", "shape holds -2, not a non-negative integer"},
      {R"({"a":{"dtype":"F32","shape":[2],"data_offsets":[0,8.5]}})", "AAAABBBB", "data_offsets holds 8.5"},
      {R"({"a":{"dtype":"F32","shape":[2],"data_offsets":[8,0]}})", "AAAABBBB", "ends (byte 0) before it begins (byte 8)"},
      {R"({"a":{"dtype":"F8_E4M3","shape":[8],"data_offsets":[0,8]}})", "AAAABBBB", "dtype 'F8_E4M3', which treemesh does not read"},
      {R"({"a":{"dtype":"F32","shape":[2]}})", "AAAABBBB", "no data_offsets"},
      {R"({"a":{"dtype":"F32","shape":[2],"data_offsets":[0,8],"extra":1}})", "AAAABBBB", "unknown field 'extra'"},
      {R"({"a":[1,2]})", "", "is described by array, not an object"},
      {R"({"__metadata__":{"k":1},"a":{"dtype":"F32","shape":[2],"data_offsets":[0,8]}})", "AAAABBBB",
       "__metadata__ value 'k' is a JSON number, not a string"},
      {R"({"__metadata__":{"treemesh_config":"[1]"}})", "", "__metadata__ treemesh_config is a JSON array, not an object"},
      {R"({"a":{"dtype":"F32","shape":[2],"data_offsets":[0,8]})", "AAAABBBB", "not valid JSON"},
      // The same name twice: JSON would keep one silently; the name is refused
      {R"({"a":{"dtype":"F32","shape":[1],"data_offsets":[0,4]},"a":{"dtype":"F32","shape":[1],"data_offsets":[4,8]}})",
       "AAAABBBB", "the header lists tensor 'a' twice"},
  };
  for (const auto& c : cases) {
    const std::string e = error_of(file_of(c.header, c.data));
    EXPECT_NE(e.find(c.message), std::string::npos) << c.header << "\n -> " << e;
    EXPECT_EQ(e.find('\n'), std::string::npos) << e;
    EXPECT_EQ(e.rfind(ckpt_test::scratch("hostile.safetensors") + ": ", 0), 0u) << "starts with the file: " << e;
  }
  // Nesting deep enough to overflow a recursive parser's stack is refused while parsing.
  EXPECT_NE(error_of(file_of("{\"a\":" + std::string(100000, '[') + std::string(100000, ']') + "}", "")).find("nested deeper"),
            std::string::npos);
  // An empty tensor (a zero extent) holds no bytes and is valid.
  EXPECT_EQ(error_of(file_of(R"({"e":{"dtype":"F32","shape":[0,3],"data_offsets":[0,0]}})", "")), "");
}

// The streaming writer: atomic (nothing at PATH until finish, the temporary file gone when
// abandoned), byte counts checked, names unique; its output is encode_safetensors'.
TEST(CkptSafetensors, WriterIsAtomicAndMatchesTheEncoder) {
  const std::string path = ckpt_test::scratch("w.safetensors");
  const std::vector<float> a = {1.f, 2.f, 3.f};
  const std::vector<int64_t> b = {7, -8};
  {
    SafetensorsWriter w(path, {{"a", DType::Float32, {3}}, {"b", DType::Int64, {1, 2}}}, {{"k", "v"}});
    w.write_next(a.data(), 12);
    EXPECT_THROW(w.write_next(b.data(), 8), Error);  // b is 16 bytes
  }
  EXPECT_FALSE(std::filesystem::exists(path));
  for (const auto& e : std::filesystem::directory_iterator(std::filesystem::path(path).parent_path()))
    EXPECT_EQ(e.path().filename().string().find("w.safetensors.tmp"), std::string::npos) << e.path();
  {
    SafetensorsWriter w(path, {{"a", DType::Float32, {3}}, {"b", DType::Int64, {1, 2}}}, {{"k", "v"}});
    w.write_next(a.data(), 12);
    w.write_next(b.data(), 16);
    w.finish();
  }
  const std::string want = encode_safetensors({{"a", DType::Float32, {3}, std::string(reinterpret_cast<const char*>(a.data()), 12)},
                                               {"b", DType::Int64, {1, 2}, std::string(reinterpret_cast<const char*>(b.data()), 16)}},
                                              {{"k", "v"}});
  EXPECT_EQ(ckpt_test::slurp(path), want);
  SafetensorsFile f = SafetensorsFile::open(path);
  EXPECT_EQ(f.metadata().at("k"), "v");
  ASSERT_NE(f.find("b"), nullptr);
  std::vector<int64_t> got(2);
  f.read_tensor(*f.find("b"), got.data(), 16);
  EXPECT_EQ(got, b);
  EXPECT_THROW(SafetensorsWriter(path, {{"a", DType::Float32, {1}}, {"a", DType::Float32, {1}}}), Error);
}
