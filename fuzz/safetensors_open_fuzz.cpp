// Fuzz target: an arbitrary byte string as a safetensors weights file (header length,
// JSON header, range tiling, every tensor read back), through WeightsSource as the loaders
// open it (dispatch by content, the treemesh config in __metadata__, the inferred model
// config). WeightsSource reads files, so the input goes through a temporary file. Built as
// ckpt_open_fuzz.cpp says.
#include <unistd.h>

#include <cstdint>
#include <cstdio>
#include <string>
#include <vector>

#include "treemesh/ckpt/safetensors_file.hpp"
#include "treemesh/ckpt/weights_source.hpp"
#include "treemesh/error.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  static const std::string path = "/tmp/treemesh_safetensors_fuzz_" + std::to_string(::getpid()) + ".safetensors";
  FILE* f = std::fopen(path.c_str(), "wb");
  if (!f) return 0;
  std::fwrite(data, 1, size, f);
  std::fclose(f);
  try {
    auto st = treemesh::SafetensorsFile::open(path);
    for (const auto& t : st.tensors()) {
      std::vector<unsigned char> buf(t.bytes());  // bounded by the file size at open
      st.read_tensor(t, buf.data(), buf.size());
    }
  } catch (const treemesh::Error&) {
  }
  try {
    auto src = treemesh::WeightsSource::open(path);
    for (const auto& t : src.tensors())
      if (src.int8_scale(t)) {  // int8 weights with their scales: dequantized (numel <= file bytes)
        std::vector<float> w(static_cast<size_t>(t.numel()));
        src.read_as(t, treemesh::DType::Float32, w.data(), w.size() * sizeof(float));
      }
    (void)src.model_config();
    src.check_point_embed_basis();
  } catch (const treemesh::Error&) {
  }
  std::remove(path.c_str());
  return 0;
}
