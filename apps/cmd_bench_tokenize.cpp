// treemesh bench tokenize MESH... : encode and decode speed in faces per second.
// The Google Benchmark program for the same code is bench/tokenizer_bench.cpp.
#include <fmt/format.h>

#include <algorithm>
#include <chrono>
#include <nlohmann/json.hpp>

#include "command.hpp"
#include "options.hpp"
#include "treemesh/error.hpp"
#include "treemesh/mesh/io.hpp"
#include "treemesh/mesh/quantize.hpp"
#include "treemesh/token/tree_sequence.hpp"

namespace {

using namespace treemesh;

struct TokenizerTiming {
  int64_t faces = 0;
  double prepare_s = 0;  // normalize + quantize + clean + sort (median)
  double encode_s = 0;   // encode_traversal + decoder sequence (median)
  double decode_s = 0;   // decode_sequence (median)
};

// Median wall time of `repeats` runs of f. [O(repeats)]
template <typename F>
double median_seconds(int repeats, F&& f) {
  std::vector<double> t;
  for (int i = 0; i < std::max(1, repeats); ++i) {
    auto t0 = std::chrono::steady_clock::now();
    f();
    t.push_back(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
  }
  std::sort(t.begin(), t.end());
  return t[t.size() / 2];
}

// Times the tokenizer on `m` (file reading excluded): median of `repeats` runs each.
// Throws Error if the mesh is not tokenizable at `bits`. [O(repeats F log F)]
TokenizerTiming time_tokenizer(const std::string& name, const Mesh& m, int bits, int repeats) {
  TokenizerTiming r;
  QuantMesh q;
  r.prepare_s = median_seconds(repeats, [&] {
    Mesh n = m;
    normalize(n, NormalizeMode::Training);
    q = quantize_and_clean(n, bits);
  });
  r.faces = static_cast<int64_t>(q.F.size());
  DecoderSequence s;
  r.encode_s = median_seconds(repeats, [&] { s = to_decoder_sequence(encode_traversal(q)); });
  int64_t decoded = 0;
  r.decode_s = median_seconds(repeats, [&] {
    decoded = static_cast<int64_t>(decode_sequence(s, static_cast<int32_t>(q.V.size())).faces.size());
  });
  if (decoded != r.faces) fail("{}: decoding gave {} faces, expected {}", name, decoded, r.faces);
  return r;
}

const bool registered = cli::add_command(
    "bench tokenize", "Tokenizer encode/decode speed on meshes (file reading excluded)", [](CLI::App& sub) {
      auto files = std::make_shared<std::vector<std::string>>();
      auto bits = std::make_shared<int>(QuantMesh{}.bits);
      auto repeats = std::make_shared<int>(9);
      auto as_json = std::make_shared<bool>(false);
      sub.add_option("MESH", *files, "mesh files")->required();
      cli::add_bits_option(sub, *bits);
      sub.add_option("--repeats", *repeats, "runs per measurement; the median is reported")->check(CLI::Range(1, 1000));
      sub.add_flag("--json", *as_json, "one JSON object with encode_faces_per_s and decode_faces_per_s");
      return [=] {
        nlohmann::json per = nlohmann::json::array();
        double faces = 0, prep = 0, enc = 0, dec = 0;
        for (auto& f : *files) {
          TokenizerTiming t = time_tokenizer(f, read_mesh(f), *bits, *repeats);
          faces += static_cast<double>(t.faces);
          prep += t.prepare_s;
          enc += t.encode_s;
          dec += t.decode_s;
          per.push_back({{"file", f}, {"faces", t.faces}, {"prepare_ms", t.prepare_s * 1e3},
                         {"encode_ms", t.encode_s * 1e3}, {"decode_ms", t.decode_s * 1e3},
                         {"encode_faces_per_s", t.faces / t.encode_s}, {"decode_faces_per_s", t.faces / t.decode_s}});
          if (!*as_json)
            fmt::print("{}: {} faces  prepare {:.3f} ms  encode {:.3f} ms ({:.3g} faces/s)  decode {:.3f} ms ({:.3g} faces/s)\n",
                       f, t.faces, t.prepare_s * 1e3, t.encode_s * 1e3, t.faces / t.encode_s, t.decode_s * 1e3,
                       t.faces / t.decode_s);
        }
        if (*as_json) {
          nlohmann::json j{{"bits", *bits}, {"repeats", *repeats}, {"faces", faces},
                           {"prepare_faces_per_s", faces / prep}, {"encode_faces_per_s", faces / enc},
                           {"decode_faces_per_s", faces / dec}, {"meshes", per}};
          fmt::print("{}\n", j.dump(2));
        } else if (files->size() > 1) {
          fmt::print("total: {} faces  encode {:.3g} faces/s  decode {:.3g} faces/s\n", faces, faces / enc, faces / dec);
        }
        return 0;
      };
    });

}  // namespace
