// treemesh score MESH --model M: teacher-forced loss of a mesh under a model, per
// coordinate and per decoder position (perplexity); the training forward's numbers.
#include <cmath>
#include <cstdio>

#include <nlohmann/json.hpp>

#include "command.hpp"
#include "model_cli_util.hpp"
#include "treemesh/error.hpp"
#include "treemesh/mesh/io.hpp"
#include "treemesh/mesh/quantize.hpp"
#include "treemesh/mesh/sampling.hpp"
#include "treemesh/model/training_forward.hpp"
#include "treemesh/token/tree_sequence.hpp"

namespace treemesh::cli {
namespace {

struct ScoreArgs {
  std::string mesh;
  ModelArgs model;
  uint64_t seed = 0;
  bool json = false;
};

int run_score(const ScoreArgs& a) {
  auto loaded = load_cli_model(a.model);
  const auto& cfg = loaded.config;
  Mesh m = read_mesh(a.mesh);
  normalize(m, NormalizeMode::Training);
  QuantMesh q = quantize_and_clean(m, cfg.quant_bits);
  TrainingExample ex;
  ex.sequence = to_training_sequence(to_decoder_sequence(encode_traversal(q)));
  ex.vertices = q.V;
  for (auto& p : sample_surface_points(m, cfg.input_points, a.seed))
    ex.points.push_back({float(p[0]), float(p[1]), float(p[2])});
  torch::NoGradGuard ng;
  auto loss = training_forward(*loaded.model, make_training_batch({&ex}, cfg.quant_bits));
  const double z = loss.z.item<double>(), y = loss.y.item<double>(), x = loss.x.item<double>();
  // NLL per decoder position: z at every position, y and x at vertex positions
  const double nll = (z * double(loss.positions) + (y + x) * double(loss.vertex_positions)) / double(loss.positions);
  nlohmann::ordered_json j;
  j["mesh"] = a.mesh;
  j["faces"] = q.F.size();
  j["positions"] = loss.positions;
  j["vertex_positions"] = loss.vertex_positions;
  j["loss_z"] = z;
  j["loss_y"] = y;
  j["loss_x"] = x;
  j["loss_ce"] = loss.ce.item<double>();
  j["latent_l2"] = loss.latent_l2.item<double>();
  j["loss_total"] = loss.total.item<double>();
  j["nll_per_position"] = nll;
  j["perplexity_per_position"] = std::exp(nll);
  if (a.json) {
    std::printf("%s\n", j.dump(2).c_str());
  } else {
    std::printf("%s: %zu faces, %lld positions (%lld vertex targets)\n", a.mesh.c_str(), q.F.size(),
                (long long)loss.positions, (long long)loss.vertex_positions);
    std::printf("loss z %.4f  y %.4f  x %.4f  ce %.4f  latent_l2 %.4f  total %.4f\n", z, y, x, loss.ce.item<double>(),
                loss.latent_l2.item<double>(), loss.total.item<double>());
    std::printf("per position: nll %.4f  perplexity %.3f\n", nll, std::exp(nll));
  }
  return 0;
}

const bool registered = add_command("score", "teacher-forced loss and perplexity of a mesh under a model", [](CLI::App& sub) {
  auto a = std::make_shared<ScoreArgs>();
  sub.add_option("mesh", a->mesh, "mesh file")->required();
  add_model_options(sub, a->model, "fp32");
  sub.add_option("--seed", a->seed, "point sampling seed")->capture_default_str();
  sub.add_flag("--json", a->json, "print JSON");
  return [a] { return run_score(*a); };
});

}  // namespace
}  // namespace treemesh::cli
