// Correctness bar of training: a small model trained on three real game meshes (CC-BY-SA
// fixtures) memorizes them, and greedy generation from each mesh's point cloud gives back
// exactly that mesh's faces. This ties together the tokenizer, the training forward, the
// trainer, generation and detokenization: any disagreement between them fails here.
// The same model then completes each mesh from half of it (`treemesh complete`, the faces of
// the first half of its sequence): the forced prefix, the tree state it leaves and the join
// must give back exactly the whole mesh, for every sample of --samples 2.
#include <filesystem>

#include <gtest/gtest.h>
#include <torch/torch.h>

#include <sys/wait.h>
#include <unistd.h>

#include <fstream>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "core/test_util.hpp"
#include "treemesh/data/augment.hpp"
#include "treemesh/data/training_sample.hpp"
#include "treemesh/error.hpp"
#include "treemesh/token/completion.hpp"
#include "treemesh/mesh/formats/point_cloud.hpp"
#include "treemesh/mesh/io.hpp"
#include "treemesh/nn/model_weights.hpp"
#include "treemesh/mesh/quantize.hpp"
#include "treemesh/mesh/sampling.hpp"
#include "treemesh/nn/generate.hpp"
#include "treemesh/train/trainer.hpp"

namespace treemesh {
namespace {

namespace fs = std::filesystem;

TEST(TrainMemorize, GreedyGenerationReproducesTrainedMeshes) {
  TrainConfig c;
  c.files = test::real_game_meshes();
  c.preset = "tiny";  // with the "model" fields below overriding it
  c.model = model_preset("tiny");
  c.model.width = 128, c.model.depth = 3, c.model.heads = 2, c.model.head_dim = 64;
  c.model.point_width = 64, c.model.latent_queries = 64, c.model.latent_dim = 16;
  c.model.input_points = 1024;
  c.augment = false;           // memorize the meshes as they are
  c.noise_probability = 0;
  c.steps = 600, c.stop_loss = 0.02, c.batch = 3, c.warmup = 20, c.lr = 2e-3, c.min_lr = 2e-4, c.clip = 1.0;
  c.weight_decay = 0;
  c.checkpoint_every = 1000, c.val_every = 1000, c.val_samples = 0;
  c.progress = false;
  c.seed = 7;
  const std::string out = (fs::temp_directory_path() / ("treemesh_train_memorize_" + std::to_string(::getpid()))).string();
  fs::remove_all(out);
  const std::string cfg = out + ".json", weights = out + ".tmw";
  write_file_atomic(cfg, train_config_to_json(c));

  // Train and export through the CLI, as a user would.
  auto cli = [](const std::string& args) {
    return std::system((treemesh::test::cli() + " " + args + " 2>/dev/null").c_str());
  };
  ASSERT_EQ(cli("train --config " + cfg + " --out " + out + " -q"), 0);
  std::vector<double> losses;
  {
    std::ifstream log(out + "/log.jsonl");
    std::string line;
    while (std::getline(log, line)) losses.push_back(nlohmann::json::parse(line)["loss"].get<double>());
  }
  ASSERT_GE(losses.size(), 10u);
  EXPECT_LT(losses.back(), 0.05) << "the model did not fit three meshes in " << losses.size() << " steps";
  ASSERT_EQ(cli("train --out " + out + " --export " + weights + " --dtype fp32"), 0);

  // Load the exported weights as `treemesh generate --model` does.
  LoadedModel loaded = load_model(weights);
  TreeMeshGPT model = loaded.model;
  model->eval();
  auto source = make_file_source(c.files);
  SampleOptions so;
  so.bits = c.model.quant_bits, so.points = c.model.input_points, so.augment = false, so.noise_probability = 0;
  for (int64_t i = 0; i < source->size(); ++i) {
    // The mesh as the trainer saw it, and a point cloud of it drawn with a seed never used
    // in training.
    PreparedSample s = prepare_sample(source->load(i), so, 12345 + uint64_t(i));
    std::vector<Face> truth_faces;
    {
      DecodeResult d = decode_sequence(s.sequence, int32_t(s.vertices.size()));
      truth_faces = d.faces;
    }
    ASSERT_EQ(int64_t(truth_faces.size()), s.faces);
    auto pts = torch::empty({int64_t(s.points.size()), 3});
    for (size_t p = 0; p < s.points.size(); ++p)
      for (int k = 0; k < 3; ++k) pts[int64_t(p)][k] = s.points[p][k];
    GenerateOptions go;
    go.sampling.greedy = true;
    go.max_steps = s.sequence.size() + 64;
    GenerateResult g = generate_mesh(*model, pts, go);
    EXPECT_EQ(g.stop_reason, "eos") << source->name(i);
    EXPECT_EQ(test::position_faces(g.mesh.V, g.mesh.F), test::position_faces(s.vertices, truth_faces))
        << source->name(i) << ": generated " << g.mesh.F.size() << " faces, mesh has " << truth_faces.size();

    // Completion from the faces of the first half of the sequence, through the CLI: the
    // source mesh's own faces (in its corner order, which the tokenizer's face order depends
    // on) that the first k targets emit, k right after a face near the middle whose partial
    // is tokenizable (a cut can leave a bowtie vertex, which the tokenizer refuses).
    Mesh normalized = source->load(i);
    apply_augmentation(normalized, AugmentDraw{});  // what prepare_sample does without augmentation
    ASSERT_EQ(quantize_and_clean(normalized, so.bits).V, s.vertices);
    Mesh partial;
    for (double fraction : {0.5, 0.45, 0.55, 0.4, 0.6, 0.35, 0.65}) {
      TreeDecoder half;
      int64_t k = 0;
      const size_t want = size_t(double(truth_faces.size()) * fraction);
      while (half.faces().size() < want) ASSERT_TRUE(half.push(s.sequence.targets[size_t(k++)]));
      Mesh p = test::faces_landing_on(normalized, so.bits, s.vertices, half.faces());
      try {
        if (completion_prefix(p, so.bits).sequence.size() != k) continue;
      } catch (const Error&) {
        continue;
      }
      partial = std::move(p);
      break;
    }
    ASSERT_GT(partial.F.size(), 0u) << source->name(i) << ": no cut near the middle gives a tokenizable partial";
    ASSERT_LT(partial.F.size(), truth_faces.size());
    const std::string stem = out + "_" + std::to_string(i), partial_file = stem + "_half.obj",
                      points_file = stem + "_points.xyz", completed = stem + "_done.obj";
    write_mesh(partial, partial_file);
    std::string xyz;
    for (const auto& p : s.points) xyz += fmt::format("{:.9g} {:.9g} {:.9g}\n", p[0], p[1], p[2]);
    write_file_atomic(points_file, xyz);
    ASSERT_EQ(cli(fmt::format("complete {} --points {} -o {} --model {} --dtype fp32 --greedy --no-normalize "
                              "--point-count {} --samples 2 -q",
                              partial_file, points_file, completed, weights, s.points.size())),
              0);
    for (int sample = 0; sample < 2; ++sample) {
      const Mesh done = read_mesh(stem + "_done_" + std::to_string(sample) + ".obj");
      std::vector<IVec3> grid;
      for (const Vec3& v : done.V)
        grid.push_back({quantize_coord(v[0], so.bits), quantize_coord(v[1], so.bits), quantize_coord(v[2], so.bits)});
      // as sets: two faces of the source mesh may land on one grid face (both are kept as given)
      const auto got = test::position_faces(grid, done.F), want = test::position_faces(s.vertices, truth_faces);
      EXPECT_EQ(std::set<test::PositionFace>(got.begin(), got.end()), std::set<test::PositionFace>(want.begin(), want.end()))
          << source->name(i) << " completed from " << partial.F.size() << " of " << truth_faces.size()
          << " faces (sample " << sample << "): " << done.F.size() << " faces";
      fs::remove(stem + "_done_" + std::to_string(sample) + ".obj");
    }
    fs::remove(partial_file);
    fs::remove(points_file);
  }
  fs::remove_all(out);
  fs::remove(cfg);
  fs::remove(weights);
}

}  // namespace
}  // namespace treemesh
