// Google Benchmark: tokenizer encode and decode on the shared pig mesh and on generated
// tori of 1k..1M faces. Reports faces/s as items_per_second.
#include <benchmark/benchmark.h>

#include "treemesh_build_paths.h"  // TREEMESH_SHARED_DIR

#include "treemesh/mesh/io.hpp"
#include "primitives.hpp"
#include "treemesh/mesh/quantize.hpp"
#include "treemesh/token/tree_sequence.hpp"

using namespace treemesh;

namespace {

QuantMesh prepared(const Mesh& mesh, int bits) {
  Mesh m = mesh;
  normalize(m, NormalizeMode::Training);
  return quantize_and_clean(m, bits);
}

// 7 bits for the artist mesh (as in training); 10 bits for big tori so no faces collapse.
QuantMesh input(int64_t which) {
  if (which == 0) return prepared(read_mesh(std::string(TREEMESH_SHARED_DIR) + "/meshes/objaverse_pig.obj"), 9);
  return prepared(torus_with_faces(which), 10);
}

void BM_Prepare(benchmark::State& st) {
  Mesh m = st.range(0) == 0 ? read_mesh(std::string(TREEMESH_SHARED_DIR) + "/meshes/objaverse_pig.obj")
                            : torus_with_faces(st.range(0));
  const int bits = st.range(0) == 0 ? 9 : 10;
  for (auto _ : st) benchmark::DoNotOptimize(prepared(m, bits));
  st.SetItemsProcessed(st.iterations() * static_cast<int64_t>(m.F.size()));
}

void BM_Encode(benchmark::State& st) {
  QuantMesh q = input(st.range(0));
  for (auto _ : st) benchmark::DoNotOptimize(to_decoder_sequence(encode_traversal(q)));
  st.SetItemsProcessed(st.iterations() * static_cast<int64_t>(q.F.size()));
  st.counters["faces"] = static_cast<double>(q.F.size());
}

void BM_Decode(benchmark::State& st) {
  QuantMesh q = input(st.range(0));
  DecoderSequence s = to_decoder_sequence(encode_traversal(q));
  for (auto _ : st) benchmark::DoNotOptimize(decode_sequence(s, static_cast<int32_t>(q.V.size())));
  st.SetItemsProcessed(st.iterations() * static_cast<int64_t>(q.F.size()));
  st.counters["faces"] = static_cast<double>(q.F.size());
}

// 0 = objaverse_pig.obj (9 bits); others = generated torus with about that many faces.
#define SIZES ->Arg(0)->Arg(1000)->Arg(10000)->Arg(100000)->Arg(1000000)->Unit(benchmark::kMillisecond)
BENCHMARK(BM_Prepare) SIZES;
BENCHMARK(BM_Encode) SIZES;
BENCHMARK(BM_Decode) SIZES;

}  // namespace

BENCHMARK_MAIN();
