// Learning, not memorization: a tiny model trained from scratch on two procedural families
// (boxes and pyramids, `train --synth`, 1200 steps) must read the point clouds of held-out
// seeds, which training never draws: on validation its NLL with its own cloud beats another
// mesh's cloud by over 2 nats and a copied vertex costs less than a new one; generating from
// the held-out clouds gives one manifold component per input, 12 faces for boxes, and a
// Chamfer distance to the input's mesh well below the distance to the other family's mesh.
// Label `slow` (7-10 minutes on 2 cores).
#include <gtest/gtest.h>

#include <unistd.h>

#include <algorithm>
#include <cstdlib>
#include <filesystem>
#include <fstream>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "core/test_util.hpp"
#include "treemesh/data/synth.hpp"
#include "treemesh/eval/mesh_stats.hpp"
#include "treemesh/eval/metrics.hpp"
#include "treemesh/mesh/io.hpp"
#include "treemesh/train/train_config.hpp"

namespace treemesh {
namespace {

namespace fs = std::filesystem;

int cli(const std::string& args) { return std::system((test::cli() + " " + args).c_str()); }

TEST(TrainLearning, TinyModelReadsHeldOutPointClouds) {
  const fs::path dir = fs::temp_directory_path() / ("treemesh_learning_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir);
  TrainConfig c;
  c.synth = "box,pyramid";
  c.preset = "tiny";
  c.model = model_preset("tiny");
  c.precision = "fp32";  // the same numbers on every CPU, and faster where bf16 is not native
  c.steps = 1200, c.batch = 8, c.lr = 1e-3, c.min_lr = 1e-4, c.warmup = 50;
  c.seed = 3;
  c.checkpoint_every = 10000, c.val_every = 600, c.val_samples = 16;
  c.progress = false;
  const std::string cfg = (dir / "config.json").string(), run = (dir / "run").string();
  const std::string weights = (dir / "model.tmw").string();
  write_file_atomic(cfg, train_config_to_json(c));
  ASSERT_EQ(cli("train --config " + cfg + " --out " + run + " -q 2>/dev/null"), 0);
  ASSERT_EQ(cli("train --out " + run + " --export " + weights + " --dtype fp32 >/dev/null"), 0);

  // Held-out seeds as files, then generation as a user runs it (default sampling, seed 0).
  const std::string refs = (dir / "refs").string(), preds = (dir / "preds").string();
  ASSERT_EQ(cli("dataset synth --families box,pyramid --held-out --count 8 -o " + refs + " >/dev/null"), 0);
  ASSERT_EQ(cli("generate " + refs + " -o " + preds + " --model " + weights + " -q >/dev/null 2>&1"), 0);
  const nlohmann::json list = nlohmann::json::parse(read_file(refs + "/synth.json"))["meshes"];
  ASSERT_EQ(list.size(), 16u);

  // Validation on held-out seeds, from the run's log: the model's NLL with its own point cloud
  // beats the NLL with another mesh's cloud, and copying a vertex is cheaper than a new one.
  nlohmann::json val;
  {
    std::ifstream log(run + "/log.jsonl");
    std::string line;
    while (std::getline(log, line))
      if (auto j = nlohmann::json::parse(line); j["type"] == "val") val = j;
  }
  ASSERT_FALSE(val.is_null());
  EXPECT_GT(val["gain_other_cloud"].get<double>(), 2.0) << val.dump();
  EXPECT_LT(val["nll_copy"].get<double>(), val["nll_new"].get<double>()) << val.dump();

  // Generation: each output against its own reference, and against the reference of the
  // other family's mesh of the same index (a model blind to its cloud scores the same on both).
  std::vector<Mesh> ref_meshes, pred_meshes;
  std::vector<std::string> names;
  for (const auto& e : list) {
    const std::string name = e["file"].get<std::string>();
    ASSERT_TRUE(synth_seed_is_held_out(e["seed"].get<uint64_t>()));
    const fs::path pred_path = fs::path(preds) / name;
    ASSERT_TRUE(fs::exists(pred_path)) << name << ": no output";
    ref_meshes.push_back(read_mesh(refs + "/" + name));
    pred_meshes.push_back(read_mesh(pred_path.string()));
    names.push_back(name);
  }
  int closed = 0, manifold = 0, boxes_right = 0, pyramids_right = 0;
  std::vector<double> own, swapped;
  std::string report;
  for (size_t i = 0; i < names.size(); ++i) {
    const Mesh &pred = pred_meshes[i], &ref = ref_meshes[i];
    const bool is_box = names[i].rfind("box-", 0) == 0;
    const size_t other = i ^ 1;  // synth.json interleaves the families: box, pyramid, box, ...
    ASSERT_NE(is_box, names[other].rfind("box-", 0) == 0);
    const eval::MeshStats st = eval::compute_mesh_stats(pred);
    const double cd = eval::evaluate_pair(pred, ref, {.points = 20000}).chamfer;
    own.push_back(cd);
    swapped.push_back(eval::evaluate_pair(pred, ref_meshes[other], {.points = 20000}).chamfer);
    closed += st.watertight;
    manifold += st.manifold && st.components == 1;
    (is_box ? boxes_right : pyramids_right) += pred.F.size() == ref.F.size();
    report += fmt::format("{}: {} faces (ref {}), {}, CD {:.4f} (other family's {:.4f})\n", names[i], pred.F.size(),
                          ref.F.size(), st.watertight ? "closed" : st.manifold ? "open" : "non-manifold", cd, swapped.back());
  }
  auto median = [](std::vector<double> v) {
    std::sort(v.begin(), v.end());
    return v[v.size() / 2];
  };
  const double own_cd = median(own), swapped_cd = median(swapped);
  std::printf("learning test: %d/16 closed, %d/16 one manifold component, boxes with 12 faces %d/8, pyramids with "
              "the reference's face count %d/8, median CD %.4f (against the other family's mesh %.4f); held-out "
              "validation: point-cloud gain %.2f nats, copy NLL %.2f, new %.2f\n%s",
              closed, manifold, boxes_right, pyramids_right, own_cd, swapped_cd, val["gain_other_cloud"].get<double>(),
              val["nll_copy"].get<double>(), val["nll_new"].get<double>(), report.c_str());
  // Thresholds from measured runs (docs/train.md, "The learning test"), with a margin. Closed
  // meshes are reported, not required: in this budget the model places a copied vertex a grid
  // step or more away from the vertex it copies, so every output so far is open.
  EXPECT_GE(boxes_right, 6);
  EXPECT_GE(manifold, 12);
  EXPECT_LT(own_cd, 0.055);
  EXPECT_LT(own_cd, 0.8 * swapped_cd);
  fs::remove_all(dir);
}

}  // namespace
}  // namespace treemesh
