// TorchCheckpoint against files written by PyTorch 1.13 (tests/fixtures/ckpt, made by
// scripts/make_checkpoint_fixtures.py): every tensor's bytes must match exactly.
#include <gtest/gtest.h>

#include <cstring>

#include "ckpt_test_util.hpp"
#include "treemesh/error.hpp"
#include "treemesh/ckpt/torch_checkpoint.hpp"

using namespace treemesh;
using ckpt_test::expected;
using ckpt_test::fixture;

namespace {

// Reads every tensor of `file` and compares dtype, shape, CRC-32 and first values with
// expected.json. Returns the number of tensors checked.
size_t check_all_tensors(const std::string& file) {
  const auto& exp = expected().at(file);
  TorchCheckpoint c = TorchCheckpoint::open(fixture(file));
  EXPECT_EQ(c.tensors().size(), exp.size()) << file;
  size_t checked = 0;
  for (const TensorRecord& t : c.tensors()) {
    SCOPED_TRACE(file + ": " + t.name);
    const auto& e = exp.at(t.name);
    EXPECT_EQ(dtype_name(t.dtype), e.at("dtype").get<std::string>());
    EXPECT_EQ(t.shape, e.at("shape").get<std::vector<int64_t>>());
    EXPECT_EQ(t.stride, e.at("stride").get<std::vector<int64_t>>());
    EXPECT_EQ(t.storage_offset, e.at("storage_offset").get<int64_t>());
    EXPECT_EQ(t.contiguous(), e.at("contiguous").get<bool>());
    const size_t bytes = static_cast<size_t>(t.numel()) * dtype_size(t.dtype);
    EXPECT_EQ(bytes, e.at("nbytes").get<size_t>());
    if (bytes != e.at("nbytes").get<size_t>()) continue;
    std::vector<unsigned char> buf(bytes + 1);
    c.read_tensor(t, buf.data(), bytes);
    EXPECT_EQ(ckpt_test::crc(buf.data(), bytes), e.at("crc32").get<uint32_t>());
    const auto& first = e.at("first");
    for (size_t k = 0; k < first.size(); ++k) {
      double v = 0;
      const unsigned char* p = buf.data() + k * dtype_size(t.dtype);
      switch (t.dtype) {
        case DType::Float32: { float f; std::memcpy(&f, p, 4); v = f; break; }
        case DType::Float64: std::memcpy(&v, p, 8); break;
        case DType::Float16: { uint16_t h; std::memcpy(&h, p, 2); v = half_to_float(h); break; }
        case DType::BFloat16: { uint16_t h; std::memcpy(&h, p, 2); v = bfloat16_to_float(h); break; }
        case DType::Int64: { int64_t i; std::memcpy(&i, p, 8); v = double(i); break; }
        case DType::Int32: { int32_t i; std::memcpy(&i, p, 4); v = i; break; }
        case DType::Int16: { int16_t i; std::memcpy(&i, p, 2); v = i; break; }
        case DType::Int8: { int8_t i; std::memcpy(&i, p, 1); v = i; break; }
        case DType::UInt8: v = *p; break;
        case DType::Bool: v = *p; break;
      }
      if (first[k].is_boolean()) EXPECT_EQ(v, first[k].get<bool>() ? 1.0 : 0.0);
      else EXPECT_EQ(v, first[k].get<double>()) << "element " << k;
    }
    ++checked;
  }
  return checked;
}

}  // namespace

TEST(CkptTorchCheckpoint, TinyFp32EveryTensorExact) { EXPECT_EQ(check_all_tensors("tiny_fp32.pt"), 71u); }
TEST(CkptTorchCheckpoint, TinyFp16EveryTensorExact) { EXPECT_EQ(check_all_tensors("tiny_fp16.pt"), 71u); }
TEST(CkptTorchCheckpoint, ViewsSharedStoragesAndAllDtypes) { EXPECT_EQ(check_all_tensors("views.pt"), 18u); }
TEST(CkptTorchCheckpoint, DeflateArchive) { EXPECT_EQ(check_all_tensors("views_deflate.pt"), 18u); }
TEST(CkptTorchCheckpoint, Zip64Archive) { EXPECT_EQ(check_all_tensors("views_zip64.pt"), 18u); }

TEST(CkptTorchCheckpoint, ReferenceTopLevelEntries) {
  TorchCheckpoint c = TorchCheckpoint::open(fixture("tiny_fp32.pt"));
  EXPECT_EQ(c.top_level_keys(), (std::vector<std::string>{"model", "optimizer", "step"}));
  const auto summary = c.top_level_summary();
  ASSERT_EQ(summary.size(), 3u);
  EXPECT_EQ(summary[2], "step: int 1234");
  TorchCheckpoint v = TorchCheckpoint::open(fixture("views.pt"));
  EXPECT_EQ(v.top_level_summary()[4], "big: int <9-byte int>");
  EXPECT_EQ(v.top_level_summary()[5], "neg: int -1099511627776");
}

TEST(CkptTorchCheckpoint, SharedStorageIsOneStorage) {
  TorchCheckpoint c = TorchCheckpoint::open(fixture("views.pt"));
  EXPECT_EQ(c.find("base")->storage_key, c.find("transposed")->storage_key);
  EXPECT_EQ(c.find("base")->storage_key, c.find("cols")->storage_key);
  const TensorRecord& base = *c.find("base");
  std::vector<float> all(static_cast<size_t>(base.storage_numel));
  c.read_storage(base.storage_key, all.data(), all.size() * 4);
  for (size_t i = 0; i < all.size(); ++i) EXPECT_EQ(all[i], float(i));
  EXPECT_THROW(c.read_storage(base.storage_key, all.data(), all.size() * 4 - 4), Error);
  EXPECT_THROW(c.read_storage("views/data/999", all.data(), all.size() * 4), Error);
}

TEST(CkptTorchCheckpoint, WrongDestinationSizeIsAnError) {
  TorchCheckpoint c = TorchCheckpoint::open(fixture("tiny_fp32.pt"));
  const TensorRecord& t = c.tensors().front();
  std::vector<unsigned char> buf(static_cast<size_t>(t.numel()) * 4 + 4);
  EXPECT_THROW(c.read_tensor(t, buf.data(), buf.size()), Error);
}

TEST(CkptTorchCheckpoint, MissingDictKeyNamesTheKeys) {
  try {
    TorchCheckpoint::open(fixture("tiny_fp16.pt"), "state_dict");
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("no 'state_dict' entry"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("top-level keys: model"), std::string::npos) << e.what();
  }
  // The top-level dict itself is not a state dict (its 'step' is an int).
  EXPECT_THROW(TorchCheckpoint::open(fixture("tiny_fp32.pt"), ""), Error);
}
