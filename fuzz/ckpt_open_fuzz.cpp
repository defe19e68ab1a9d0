// Fuzz target: an arbitrary byte string as a PyTorch checkpoint (zip + restricted pickle,
// every tensor read back) and as a bare pickle for the restricted unpickler.
// Built by fuzz/CMakeLists.txt: always as a replay program for ctest, and with
// -DTREEMESH_BUILD_FUZZ=ON under clang as a libFuzzer program (scripts/fuzz.sh).
#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "treemesh/ckpt/restricted_unpickler.hpp"
#include "treemesh/ckpt/torch_checkpoint.hpp"
#include "treemesh/error.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string_view bytes(reinterpret_cast<const char*>(data), size);
  try {
    auto c = treemesh::TorchCheckpoint::open_bytes(std::string(bytes), "fuzz.pt");
    for (const auto& t : c.tensors()) {
      if (t.numel() > (int64_t{1} << 24)) continue;  // the archive is in memory; cap test allocations
      std::vector<unsigned char> buf(static_cast<size_t>(t.numel()) * treemesh::dtype_size(t.dtype));
      c.read_tensor(t, buf.data(), buf.size());
    }
  } catch (const treemesh::Error&) {
  }
  try {  // the input itself, not a copy: libFuzzer's buffer ends where the input does
    treemesh::unpickle_restricted(bytes, "fuzz.pkl");
  } catch (const treemesh::Error&) {
  }
  return 0;
}
