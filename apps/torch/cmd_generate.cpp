// treemesh generate INPUT -o OUT.obj: a mesh from a point cloud (or from points sampled on
// a mesh) with the KV-cached TreeMeshGPT decoder. Ctrl-C writes the mesh generated so far.
#include <atomic>
#include <csignal>
#include <cstdio>

#include "command.hpp"
#include "model_cli_util.hpp"
#include "treemesh/error.hpp"
#include "treemesh/mesh/io.hpp"
#include "treemesh/mesh/orient.hpp"
#include "treemesh/model/generate.hpp"
#include "treemesh/model/point_input.hpp"

namespace treemesh::cli {
namespace {

std::atomic<bool> g_interrupt{false};
extern "C" void on_sigint(int) { g_interrupt.store(true); }

struct GenerateArgs {
  std::string input, output;
  ModelArgs model;
  uint64_t seed = 0;
  int64_t points = 0;
  std::string sampling = "uniform";
  int64_t max_faces = 0, max_steps = 0, decimate = 0;
  bool quiet = false, no_fix_normals = false;
  SamplingParams sampler;  // the sampling options write straight into it
};

int run_generate(const GenerateArgs& a) {
  PointInputOptions pin;
  pin.sampling = a.sampling == "fps" ? PointSampling::Fps : PointSampling::Uniform;
  pin.decimate_faces = a.decimate;
  pin.seed = a.seed;
  auto loaded = load_cli_model(a.model);
  pin.points = a.points > 0 ? a.points : (pin.sampling == PointSampling::Fps ? 4096 : loaded.config.input_points);
  auto pts = prepare_input_points(a.input, pin);
  auto points = torch::from_blob(pts.data(), {int64_t(pts.size()), 3}, torch::kFloat).clone();

  GenerateOptions opt;
  opt.seed = a.seed;
  opt.sampling = a.sampler;
  opt.max_faces = a.max_faces;
  opt.max_steps = a.max_steps;
  opt.interrupt = &g_interrupt;
  if (!a.quiet)
    opt.progress = [](const GenerateProgress& p) {
      std::fprintf(stderr, "\rfaces %lld | steps %lld | %.1f tokens/s | stack %lld | components %lld   ",
                   (long long)p.faces, (long long)p.steps, p.tokens_per_second, (long long)p.stack_depth,
                   (long long)p.components);
      std::fflush(stderr);
    };
  g_interrupt.store(false);
  auto previous = std::signal(SIGINT, on_sigint);
  GenerateResult r;
  try {
    r = generate_mesh(*loaded.model, points, opt);
  } catch (...) {
    std::signal(SIGINT, previous);
    throw;
  }
  std::signal(SIGINT, previous);
  if (!a.quiet) std::fprintf(stderr, "\n");
  Mesh out = assemble_output(r.mesh);
  if (out.F.empty()) fail("{}: no faces generated ({} steps, stopped by {})", a.input, r.steps, r.stop_reason);
  if (!a.no_fix_normals) {  // the reference's final trimesh fix_normals()
    OrientReport o = fix_normals(out);
    if (!a.quiet && (o.flipped || o.inverted))
      std::fprintf(stderr, "fix-normals: %lld faces flipped for consistent winding%s\n", (long long)o.flipped,
                   o.inverted ? ", then all inverted (negative volume)" : "");
  }
  write_mesh(out, a.output);
  std::printf("%s: %zu faces, %zu vertices, %lld steps in %.1f s (%.1f tokens/s), stopped by %s\n", a.output.c_str(),
              out.F.size(), out.V.size(), (long long)r.steps, r.seconds, double(r.steps) / std::max(1e-9, r.seconds),
              r.stop_reason.c_str());
  return r.interrupted ? 130 : 0;
}

const bool registered = add_command("generate", "generate a mesh from a point cloud or a mesh's surface", [](CLI::App& sub) {
  auto a = std::make_shared<GenerateArgs>();
  sub.add_option("input", a->input, "mesh (points are sampled on it) or point cloud (.xyz, .ply without faces)")
      ->required();
  sub.add_option("-o,--output", a->output, "output mesh (.obj, .ply, .glb)")->required();
  add_model_options(sub, a->model, "bf16");
  sub.add_option("--seed", a->seed, "sampling seed (points and tokens)")->capture_default_str();
  sub.add_option("--points", a->points, "input points (default: 8192 uniform, 4096 fps)");
  sub.add_option("--sampling", a->sampling, "uniform (by area) or fps (farthest points of 10x uniform)")
      ->check(CLI::IsMember({"uniform", "fps"}))
      ->capture_default_str();
  sub.add_option("--max-faces", a->max_faces, "stop after this many faces (0: no limit)");
  sub.add_option("--max-steps", a->max_steps, "decoder positions (0: the model's limit, 30000)");
  sub.add_option("--decimate", a->decimate, "simplify the input mesh to about N faces first (meshoptimizer)");
  // Sampling. CLI11 runs option callbacks in the order they are added, so --paper (which
  // replaces the whole SamplingParams) is added first and the options below refine it,
  // wherever they stand on the command line.
  sub.add_flag_callback("--paper", [a] { a->sampler = SamplingParams::paper(); },
                        "paper settings: top-k 5, pop temperatures 1 / 0.4 / 0.2 at stack 10 / 30");
  sub.add_option("--top-k", a->sampler.top_k, "z, y and x draw from their k largest logits (0: all)")
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
  sub.add_option_function<double>(
         "--temperature", [a](double t) { a->sampler.temperature = TemperatureSchedule::constant(t); },
         "one temperature at every step (default: 1 at component starts, 0.7 / 0.5 / 0.2 at pops by stack "
         "depth < 10 / < 100 / more)")
      ->check(CLI::PositiveNumber);
  sub.add_option("--n-eos", a->sampler.eos_bias_per_component, "EOS logit bias added per new component")
      ->capture_default_str();
  sub.add_flag("--greedy", a->sampler.greedy, "argmax decoding (no sampling)");
  sub.add_flag("--no-fix-normals", a->no_fix_normals,
               "keep the generated winding (default: make it consistent, then outward, as the reference)");
  sub.add_flag("--quiet,-q", a->quiet, "no progress line");
  return [a] { return run_generate(*a); };
});

}  // namespace
}  // namespace treemesh::cli
