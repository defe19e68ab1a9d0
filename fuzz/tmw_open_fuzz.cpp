// Fuzz target: an arbitrary byte string as a .tmw weights file (header, config JSON, tensor
// table, every tensor read back with its CRC). WeightsFile reads files, so the input goes
// through a temporary file. Built as ckpt_open_fuzz.cpp says.
#include <unistd.h>

#include <cstdint>
#include <cstdio>
#include <string>
#include <vector>

#include "treemesh/ckpt/weights_file.hpp"
#include "treemesh/error.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  static const std::string path = "/tmp/treemesh_tmw_fuzz_" + std::to_string(::getpid()) + ".tmw";
  FILE* f = std::fopen(path.c_str(), "wb");
  if (!f) return 0;
  std::fwrite(data, 1, size, f);
  std::fclose(f);
  try {
    auto w = treemesh::WeightsFile::open(path);
    for (const auto& t : w.tensors()) {
      std::vector<unsigned char> buf(t.bytes);  // bounded by the file size at open
      w.read_tensor(t, buf.data(), buf.size());
    }
  } catch (const treemesh::Error&) {
  }
  std::remove(path.c_str());
  return 0;
}
