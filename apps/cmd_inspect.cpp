// treemesh inspect MESH... : what the pipeline and the tokenizer make of each mesh.
#include <fmt/format.h>

#include <nlohmann/json.hpp>

#include "command.hpp"
#include "options.hpp"
#include "treemesh/mesh/halfedge.hpp"
#include "treemesh/mesh/pipeline.hpp"
#include "treemesh/token/tree_sequence.hpp"

namespace {

using nlohmann::json;
using namespace treemesh;

json inspect_one(const std::string& path, int bits, NormalizeMode mode) {
  PreparedMesh p = prepare_mesh(path, bits, mode);
  const QuantMesh& q = p.quantized;
  Topology topo = analyze_topology(q);
  json j{{"file", path},
         {"bits", bits},
         {"input", {{"vertices", p.input.V.size()}, {"faces", p.input.F.size()}}},
         {"cleaned", {{"vertices", q.V.size()}, {"faces", q.F.size()}}},
         {"removed",
          {{"merged_vertices", p.report.merged_vertices},
           {"unreferenced_vertices", p.report.unreferenced_vertices},
           {"degenerate_faces", p.report.degenerate_faces},
           {"duplicate_faces", p.report.duplicate_faces}}},
         {"components", topo.components},
         {"boundary_loops", topo.boundary_loops},
         {"boundary_edges", topo.boundary_edges},
         {"closed", topo.closed},
         {"tokenizable", topo.tokenizable()}};
  json reasons = json::array();
  for (auto& i : topo.issues) reasons.push_back(i.message);
  j["reasons"] = reasons;
  const int64_t naive = static_cast<int64_t>(naive_tokens(q).size());
  j["naive_length"] = naive;
  if (topo.tokenizable()) {
    Traversal t = encode_traversal(q);
    const int64_t dec = to_decoder_sequence(t).size();
    j["tree_components"] = t.components.size();
    j["tree_length"] = t.size();
    j["decoder_length"] = dec;
    j["ratio"] = static_cast<double>(naive) / static_cast<double>(t.size());
  }
  return j;
}

void print_text(const json& j) {
  fmt::print("{}\n", j["file"].get<std::string>());
  fmt::print("  input        {} vertices, {} faces\n", j["input"]["vertices"].get<int64_t>(), j["input"]["faces"].get<int64_t>());
  const auto& r = j["removed"];
  fmt::print("  cleaned      {} vertices, {} faces at {} bits (merged {} vertices, dropped {} unreferenced "
             "vertices, {} degenerate and {} duplicate faces)\n",
             j["cleaned"]["vertices"].get<int64_t>(), j["cleaned"]["faces"].get<int64_t>(), j["bits"].get<int>(),
             r["merged_vertices"].get<int64_t>(), r["unreferenced_vertices"].get<int64_t>(),
             r["degenerate_faces"].get<int64_t>(), r["duplicate_faces"].get<int64_t>());
  fmt::print("  topology     components {}, boundary loops {} ({} boundary edges){}\n", j["components"].get<int64_t>(),
             j["boundary_loops"].get<int64_t>(), j["boundary_edges"].get<int64_t>(), j["closed"].get<bool>() ? ", closed" : "");
  if (j["tokenizable"].get<bool>()) {
    fmt::print("  tokenizable  yes\n");
    fmt::print("  tree         {} steps (2F + 2C, C = {}), {} with SOS/SOS2/EOS\n", j["tree_length"].get<int64_t>(),
               j["tree_components"].get<int64_t>(), j["decoder_length"].get<int64_t>());
    fmt::print("  naive        {} tokens (9 per face); tree sequence is {:.2f}x shorter\n", j["naive_length"].get<int64_t>(),
               j["ratio"].get<double>());
  } else {
    fmt::print("  tokenizable  no: {}\n", j["reasons"][0].get<std::string>());
    fmt::print("  naive        {} tokens (9 per face)\n", j["naive_length"].get<int64_t>());
  }
}

const bool registered = treemesh::cli::add_command(
    "inspect", "Faces, topology, manifold verdict and sequence lengths of meshes", [](CLI::App& sub) {
      auto files = std::make_shared<std::vector<std::string>>();
      auto bits = std::make_shared<int>(QuantMesh{}.bits);
      auto as_json = std::make_shared<bool>(false);
      auto no_norm = std::make_shared<bool>(false);
      sub.add_option("MESH", *files, "mesh files (anything assimp reads)")->required();
      treemesh::cli::add_bits_option(sub, *bits);
      sub.add_flag("--json", *as_json, "machine-readable output (one JSON array)");
      sub.add_flag("--no-normalize", *no_norm, "coordinates are already in [-0.5, 0.5]: only quantize");
      return [=] {
        json all = json::array();
        for (auto& f : *files) {
          json j = inspect_one(f, *bits, *no_norm ? NormalizeMode::None : NormalizeMode::Training);
          if (*as_json) all.push_back(j); else print_text(j);
        }
        if (*as_json) fmt::print("{}\n", all.dump(2));
        return 0;
      };
    });

}  // namespace
