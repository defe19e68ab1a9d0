// treemesh score MESH... --model M: teacher-forced loss of meshes under a model, per
// coordinate and per decoder position (perplexity); the training forward's numbers. With
// --by-target, the NLL split by what each target asks (STOP, a vertex already in the mesh, a
// new vertex, EOS) and the point-cloud gain: how much worse the model does with another
// mesh's point cloud, and with no point cloud at all (zero latents).
#include <unistd.h>

#include <cmath>
#include <cstdio>

#include <nlohmann/json.hpp>

#include "command.hpp"
#include "full_commands.hpp"
#include "model_cli_util.hpp"
#include "treemesh/data/dataset.hpp"
#include "treemesh/data/training_sample.hpp"
#include "treemesh/error.hpp"
#include "treemesh/mesh/io.hpp"
#include "treemesh/mesh/quantize.hpp"
#include "treemesh/mesh/sampling.hpp"
#include "treemesh/mesh/formats/point_cloud.hpp"
#include "treemesh/model/point_input.hpp"
#include "treemesh/util/safetensors_writer.hpp"
#include "options.hpp"
#include "treemesh/nn/training_forward.hpp"
#include "treemesh/token/tree_sequence.hpp"

namespace treemesh::cli {
namespace {

using nlohmann::ordered_json;

struct ScoreArgs {
  std::vector<std::string> meshes;
  std::string data, split = "val", points, dump;
  bool no_normalize = false;
  int64_t limit = 32;
  ModelArgs model;
  uint64_t seed = 0;
  bool json = false, by_target = false, decode = false;
};

struct Scored {
  std::string name;
  TrainingExample example;
  int64_t faces = 0;
};

// A mesh file as the trainer sees it un-augmented: normalized, quantized, cleaned, its
// training sequence, and input_points surface samples. [O(F log F + points)]
Scored example_from_file(const std::string& path, const ModelConfig& cfg, uint64_t seed) {
  Scored s;
  s.name = path;
  Mesh m = read_mesh(path);
  normalize(m, NormalizeMode::Training);
  QuantMesh q = quantize_and_clean(m, cfg.quant_bits);
  s.faces = int64_t(q.F.size());
  s.example.sequence = to_training_sequence(to_decoder_sequence(encode_traversal(q)));
  s.example.vertices = q.V;
  for (auto& p : sample_surface_points(m, cfg.input_points, seed))
    s.example.points.push_back({float(p[0]), float(p[1]), float(p[2])});
  return s;
}

// A mesh scored against exactly the point cloud in `points_path` (no resampling): the cloud
// normalized as `generate` normalizes one (unless `normalize` is false: then both are taken
// as given) and the mesh mapped into the cloud's normalized frame, so that a generation's
// output and the cloud it used (generate --save-points) score as the model saw them.
// [O(F log F + points)]
Scored example_with_points(const std::string& path, const std::string& points_path, const ModelConfig& cfg,
                           bool normalize) {
  Scored s;
  s.name = path;
  std::vector<Point3f> cloud = read_point_cloud(points_path);
  NormalizeFrame frame;
  if (normalize) frame = normalize_points_for_inference(cloud);
  Mesh m = read_mesh(path);
  for (Vec3& v : m.V) {
    v = frame.from_input(v);
    for (double c : v)
      if (std::abs(c) > 0.5 + 1e-3)
        fail("{}: a vertex lies at {:.4f}, outside the cloud's normalized frame [-0.5, 0.5]{}", path, c,
             normalize ? "" : " (with --no-normalize both are taken as given)");
  }
  QuantMesh q = quantize_and_clean(m, cfg.quant_bits);
  s.faces = int64_t(q.F.size());
  s.example.sequence = to_training_sequence(to_decoder_sequence(encode_traversal(q)));
  s.example.vertices = q.V;
  s.example.points = std::move(cloud);
  return s;
}

// The per-position log-softmax of the z, y and x heads and the targets, as safetensors
// (util/safetensors_writer.hpp): log_softmax_z [N, Q+2], log_softmax_y / _x [N, Q] (y and x
// given the true z and y), target_z / _y / _x [N] int64 (-100 where not counted), and the
// decoder inputs input_kind [N], input_u / input_v [N, 3]. [O(N Q)]
void write_dump(const std::string& path, const Scored& s, const TrainingBatch& batch, const LossParts& loss,
                const std::string& model) {
  auto f32 = [](const std::string& name, torch::Tensor t) {
    t = t.squeeze(0).to(torch::kCPU, torch::kFloat).contiguous();
    SafetensorsEntry e{name, DType::Float32, t.sizes().vec(), std::string(static_cast<const char*>(t.data_ptr()), t.nbytes())};
    return e;
  };
  auto i64 = [](const std::string& name, torch::Tensor t) {
    t = t.squeeze(0).to(torch::kCPU, torch::kLong).contiguous();
    SafetensorsEntry e{name, DType::Int64, t.sizes().vec(), std::string(static_cast<const char*>(t.data_ptr()), t.nbytes())};
    return e;
  };
  std::vector<SafetensorsEntry> entries = {
      f32("log_softmax_z", torch::log_softmax(loss.logits_z, -1)),
      f32("log_softmax_y", torch::log_softmax(loss.logits_y, -1)),
      f32("log_softmax_x", torch::log_softmax(loss.logits_x, -1)),
      i64("target_z", batch.target_z), i64("target_y", batch.target_y), i64("target_x", batch.target_x),
      i64("input_kind", batch.kind), i64("input_u", batch.u_q), i64("input_v", batch.v_q),
      f32("points", batch.points)};
  write_file_atomic(path, encode_safetensors(entries, {{"format", "treemesh-score-dump"},
                                                        {"version", "1"},
                                                        {"mesh", s.name},
                                                        {"model", model},
                                                        {"faces", std::to_string(s.faces)}}));
}

// The first `limit` samples of a dataset split, prepared as the trainer's validation does
// (un-augmented, the same per-sample seeds). A sample that fails is skipped with a note.
std::vector<Scored> examples_from_dataset(const ScoreArgs& a, const ModelConfig& cfg) {
  Dataset ds = Dataset::open(a.data);
  if (ds.bits() != cfg.quant_bits)
    fail("{}: dataset has {}-bit meshes, the model is {}-bit", a.data, ds.bits(), cfg.quant_bits);
  auto source = make_dataset_source(ds);
  SampleOptions so;
  so.bits = cfg.quant_bits;
  so.points = cfg.input_points;
  so.augment = false;
  std::vector<Scored> out;
  const auto items = ds.split(a.split);
  if (items.empty()) fail("{}: split '{}' is empty", a.data, a.split);
  for (size_t i = 0; i < items.size() && int64_t(out.size()) < a.limit; ++i) {
    try {
      auto p = prepare_sample(source->load(items[i]), so, validation_sample_seed(a.seed, int64_t(i)));
      Scored s;
      s.name = source->name(items[i]);
      s.faces = p.faces;
      s.example.sequence = std::move(p.sequence);
      s.example.vertices = std::move(p.vertices);
      s.example.points = std::move(p.points);
      out.push_back(std::move(s));
    } catch (const Error& e) {
      std::fprintf(stderr, "score: %s skipped: %s\n", source->name(items[i]).c_str(), e.what());
    }
  }
  return out;
}

double per_position(const LossParts& l) {
  // z at every position, y and x at vertex positions
  return (l.z.item<double>() * double(l.positions) + (l.y + l.x).item<double>() * double(l.vertex_positions)) /
         double(l.positions);
}

ordered_json plain_report(const Scored& s, const LossParts& loss) {
  const double z = loss.z.item<double>(), y = loss.y.item<double>(), x = loss.x.item<double>();
  const double nll = per_position(loss);
  ordered_json j;
  j["mesh"] = s.name;
  j["faces"] = s.faces;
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
  return j;
}

// By-target table and point-cloud gains over all examples. The other-cloud pass gives
// example i the cloud of example i - 1 (cyclically); it needs two or more examples.
int report_by_target(const ScoreArgs& a, TreeMeshGPTImpl& model, const std::vector<Scored>& all, int bits) {
  std::vector<const TrainingExample*> ptr;
  for (auto& s : all) ptr.push_back(&s.example);
  TargetKindSums own, other, zero;
  ForwardOptions fo;
  const bool progress = all.size() > 4 && ::isatty(fileno(stderr));
  // one example at a time (memory stays one sample's); the rolled pass pairs neighbours
  for (size_t i = 0; i < ptr.size(); ++i) {
    auto batch = make_training_batch({ptr[i]}, bits);
    fo.cloud = CloudInput::Own;
    own.add(training_forward(model, batch, fo), batch);
    fo.cloud = CloudInput::Zero;
    zero.add(training_forward(model, batch, fo), batch);
    if (ptr.size() >= 2) {
      TrainingExample swapped = *ptr[i];
      swapped.points = ptr[(i + ptr.size() - 1) % ptr.size()]->points;
      auto b = make_training_batch({&swapped}, bits);
      fo.cloud = CloudInput::Own;
      other.add(training_forward(model, b, fo), b);
    }
    if (progress) std::fprintf(stderr, "\rscore: %zu/%zu", i + 1, all.size());
  }
  if (progress) std::fprintf(stderr, "\n");
  const double base = own.per_position();
  ordered_json j;
  j["examples"] = all.size();
  j["model"] = a.model.model;
  j["nll_per_position"] = base;
  ordered_json kinds = ordered_json::object();
  for (int k = 0; k < kTargetKinds; ++k) {
    ordered_json e;
    const double n = own.count[k];
    e["positions"] = int64_t(n);
    e["z"] = n > 0 ? own.z[k] / n : 0.0;
    e["y"] = n > 0 ? own.y[k] / n : 0.0;
    e["x"] = n > 0 ? own.x[k] / n : 0.0;
    e["nll"] = own.mean(k);
    kinds[target_kind_name(TargetKind(k))] = e;
  }
  j["by_target"] = kinds;
  const double other_nll = ptr.size() >= 2 ? other.per_position() : NAN;
  const double zero_nll = zero.per_position();
  if (std::isfinite(other_nll)) j["gain_other_cloud"] = other_nll - base;
  j["gain_zero_latents"] = zero_nll - base;
  if (a.json) {
    std::printf("%s\n", j.dump(2).c_str());
    return 0;
  }
  std::printf("%zu example(s), %lld positions; NLL per position %.4f (nats)\n", all.size(),
              (long long)(own.count[0] + own.count[1] + own.count[2] + own.count[3]), base);
  std::printf("%-6s %10s %8s %8s %8s %8s\n", "target", "positions", "z", "y", "x", "z+y+x");
  for (int k = 0; k < kTargetKinds; ++k) {
    const double n = own.count[k];
    if (n == 0) continue;
    std::printf("%-6s %10lld %8.3f %8.3f %8.3f %8.3f\n", target_kind_name(TargetKind(k)), (long long)n,
                own.z[k] / n, own.y[k] / n, own.x[k] / n, own.mean(k));
  }
  if (std::isfinite(other_nll))
    std::printf("point-cloud gain: another mesh's cloud %+.4f, zero latents %+.4f nats per position\n",
                other_nll - base, zero_nll - base);
  else
    std::printf("point-cloud gain: zero latents %+.4f nats per position (give two or more meshes for the "
                "other-cloud gain)\n",
                zero_nll - base);
  return 0;
}

int run_score(const ScoreArgs& a) {
  if (a.meshes.empty() == a.data.empty()) fail("score: give mesh files or --data DATASET (one of the two)");
  if ((!a.points.empty() || !a.dump.empty()) && (a.meshes.size() != 1 || !a.data.empty()))
    fail("score: --points and --dump take exactly one mesh file");
  if (a.no_normalize && a.points.empty()) fail("score: --no-normalize needs --points (the cloud to score against)");
  if (a.by_target && !a.dump.empty()) fail("score: --dump and --by-target do not go together");
  if (a.by_target && a.decode) fail("score: --decode and --by-target do not go together");
  if (!a.dump.empty()) {
    std::vector<std::string> inputs = a.meshes;
    if (!a.points.empty()) inputs.push_back(a.points);
    check_output_file(a.dump, inputs, {"safetensors"});
  }
  if (a.limit < 1) fail("score: --limit must be >= 1");
  std::string model_file;
  auto loaded = load_cli_model(a.model, /*quiet=*/a.json, &model_file);  // --json: stdout+stderr stay parseable
  const auto& cfg = loaded.config;
  std::vector<Scored> all;
  if (!a.data.empty()) all = examples_from_dataset(a, cfg);
  for (auto& path : a.meshes)
    all.push_back(a.points.empty() ? example_from_file(path, cfg, a.seed)
                                   : example_with_points(path, a.points, cfg, !a.no_normalize));
  if (all.empty()) fail("score: nothing to score");
  torch::NoGradGuard ng;
  if (a.by_target) return report_by_target(a, *loaded.model, all, cfg.quant_bits);
  ordered_json arr = ordered_json::array();
  for (auto& s : all) {
    ForwardOptions fo;
    fo.keep_logits = !a.dump.empty();
    fo.decode = a.decode;
    const TrainingBatch batch = make_training_batch({&s.example}, cfg.quant_bits);
    auto loss = training_forward(*loaded.model, batch, fo);
    if (!a.dump.empty()) write_dump(a.dump, s, batch, loss, model_file);
    auto j = plain_report(s, loss);
    if (a.json) {
      arr.push_back(j);
      continue;
    }
    std::printf("%s: %lld faces, %lld positions (%lld vertex targets)\n", s.name.c_str(), (long long)s.faces,
                (long long)loss.positions, (long long)loss.vertex_positions);
    std::printf("loss z %.4f  y %.4f  x %.4f  ce %.4f  latent_l2 %.4f  total %.4f\n", j["loss_z"].get<double>(),
                j["loss_y"].get<double>(), j["loss_x"].get<double>(), j["loss_ce"].get<double>(),
                j["latent_l2"].get<double>(), j["loss_total"].get<double>());
    std::printf("per position: nll %.4f  perplexity %.3f\n", j["nll_per_position"].get<double>(),
                j["perplexity_per_position"].get<double>());
  }
  if (a.json) std::printf("%s\n", (arr.size() == 1 ? arr[0] : arr).dump(2).c_str());
  return 0;
}

const bool registered = add_command(
    "score", std::string(full_command_help("score")),
    [](CLI::App& sub) {
      auto a = std::make_shared<ScoreArgs>();
      sub.add_option("meshes", a->meshes, "mesh files");
      sub.add_option("--data", a->data, "score a dataset's samples instead (treemesh dataset build)");
      sub.add_option("--split", a->split, "dataset split")->capture_default_str();
      sub.add_option("--limit", a->limit, "dataset samples to score (the split's first N)")->capture_default_str();
      add_model_options(sub, a->model, "fp32");
      sub.add_option("--seed", a->seed, "point sampling seed")->capture_default_str();
      sub.add_option("--points", a->points,
                     "score against exactly this point cloud (e.g. generate --save-points), normalized as generate "
                     "does; the mesh is taken into the cloud's frame");
      sub.add_flag("--no-normalize", a->no_normalize, "with --points: take the cloud and the mesh as given");
      sub.add_option("--dump", a->dump,
                     "write the per-position log-softmax of z, y, x, the targets and inputs as .safetensors");
      sub.add_flag("--decode", a->decode,
                   "teacher-forced through the decode path (prefill, then one KV-cache step per position with "
                   "generate's kernels: int8 inputs under --dtype int8); one forward otherwise");
      sub.add_flag("--by-target", a->by_target,
                   "NLL by target kind (stop, copy, new, eos) and the point-cloud gain (other cloud, zero latents)");
      sub.add_flag("--json", a->json, "print JSON");
      return [a] {
        return run_score(*a);
      };
    });

}  // namespace
}  // namespace treemesh::cli
