// libFuzzer target: an arbitrary byte string as a PyTorch checkpoint and as a .tmw file.
// Not part of the CMake build. Build and run (clang, ASan + UBSan):
//   clang++ -std=c++20 -O1 -g -fsanitize=fuzzer,address,undefined -Iinclude \
//     src/ckpt/*.cpp fuzz/ckpt_open_fuzz.cpp -lz -lfmt -o /tmp/ckpt_open_fuzz
//   mkdir -p /tmp/ckpt_corpus && cp tests/fixtures/ckpt/*.pt /tmp/ckpt_corpus/
//   /tmp/ckpt_open_fuzz -max_total_time=120 -rss_limit_mb=1024 /tmp/ckpt_corpus
#include <unistd.h>

#include <cstdint>
#include <cstdio>
#include <string>
#include <vector>

#include "treemesh/error.hpp"
#include "treemesh/ckpt/torch_checkpoint.hpp"
#include "treemesh/ckpt/weights_file.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string bytes(reinterpret_cast<const char*>(data), size);
  try {
    auto c = treemesh::TorchCheckpoint::open_bytes(bytes, "fuzz.pt");
    for (const auto& t : c.tensors()) {
      if (t.numel() > (int64_t{1} << 24)) continue;  // the archive is in memory; cap test allocations
      std::vector<unsigned char> buf(static_cast<size_t>(t.numel()) * treemesh::dtype_size(t.dtype));
      c.read_tensor(t, buf.data(), buf.size());
    }
  } catch (const treemesh::Error&) {
  }
  if (size >= 4 && bytes.compare(0, 4, "TMW1") == 0) {  // .tmw reads files: go through a temp file
    static const std::string path = "/tmp/ckpt_fuzz_" + std::to_string(::getpid()) + ".tmw";
    if (FILE* f = std::fopen(path.c_str(), "wb")) {
      std::fwrite(data, 1, size, f);
      std::fclose(f);
      try {
        auto w = treemesh::WeightsFile::open(path);
        for (const auto& t : w.tensors()) {
          std::vector<unsigned char> buf(t.bytes);
          w.read_tensor(t, buf.data(), buf.size());
        }
      } catch (const treemesh::Error&) {
      }
    }
  }
  return 0;
}
