// treemesh generate INPUT... -o OUT: meshes from point clouds (or from points sampled on
// meshes) with the KV-cached TreeMeshGPT decoder. The model is loaded once for all inputs.
// Every output path is checked before any work; SIGINT / SIGTERM write the mesh generated so
// far (atomically) and exit 130 / 143.
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <csignal>
#include <cstdio>
#include <filesystem>
#include <map>

#include <nlohmann/json.hpp>

#include "options.hpp"
#include "command.hpp"
#include "full_commands.hpp"
#include "model_cli_util.hpp"
#include "treemesh/error.hpp"
#include "treemesh/util/sha256.hpp"
#include "treemesh/version.hpp"
#include "treemesh/eval/metrics.hpp"
#include "treemesh/mesh/formats/format_table.hpp"
#include "treemesh/mesh/formats/point_cloud.hpp"
#include "treemesh/mesh/io.hpp"
#include "treemesh/mesh/orient.hpp"
#include "treemesh/mesh/sampling.hpp"
#include "treemesh/token/tree_sequence.hpp"
#include "treemesh/nn/generate.hpp"
#include "treemesh/nn/generation_pipeline.hpp"
#include "treemesh/model/point_input.hpp"

namespace fs = std::filesystem;

namespace treemesh::cli {
namespace {

struct GenerateArgs {
  std::vector<std::string> inputs;
  std::string output, save_points, version, up;
  ModelArgs model;
  uint64_t seed = 0;
  int64_t points = 0;
  std::string sampling = "uniform";
  int64_t max_faces = 0, max_steps = 0, decimate = 0;
  int64_t samples = 1, best_of = 0;  // --samples N writes every sample, --best-of N the best
  std::string trace;
  bool reference_resampling = false;
  bool keep_border = false;
  bool quiet = false, no_fix_normals = false, json = false, keep_frame = false, no_normalize = false;
  SamplingParams sampler;  // the sampling options write straight into it
  // Which input-preparation options the user gave (they win over a --version preset).
  bool set_sampling = false, set_decimate = false, set_keep_border = false;
};

// One input and where its mesh (and point cloud) go.
struct Job {
  std::string input, output, points;
};

bool is_input_file(const fs::path& p) {
  std::error_code ec;
  return fs::is_regular_file(p, ec) && format_of(p.string()) != nullptr;
}

// The jobs of a command line: each input file, and the input files of each folder (sorted,
// not recursive). One file input with an output that has an extension writes that file;
// otherwise the output is a folder (created) of NAME.obj. Everything is checked here,
// before the model is loaded. [O(inputs)]
std::vector<Job> plan_jobs(const GenerateArgs& a) {
  std::vector<std::string> files;
  for (const std::string& in : a.inputs) {
    std::error_code ec;
    if (fs::is_directory(in, ec)) {
      std::vector<std::string> found;
      for (auto& e : fs::directory_iterator(in))
        if (is_input_file(e.path())) found.push_back(e.path().string());
      if (found.empty()) usage_fail("{}: no mesh or point cloud files in this folder", in);
      std::sort(found.begin(), found.end());
      files.insert(files.end(), found.begin(), found.end());
    } else if (!fs::exists(in, ec)) {
      fail("{}: no such file or folder", in);
    } else {
      if (!format_of(in)) usage_fail("{}: unknown input format (supported: {})", in, extensions_list());
      files.push_back(in);
    }
  }
  const bool single = files.size() == 1 && a.inputs.size() == 1 && !fs::is_directory(a.inputs[0]) &&
                      !extension_of(a.output).empty() && a.output.back() != '/';
  std::vector<Job> jobs;
  if (single) {
    if (std::string problem = mesh_output_format_problem(a.output); !problem.empty()) throw UsageError(problem);
    check_mesh_output_path(a.output);
    jobs.push_back({files[0], a.output, a.save_points});
  } else {
    if (!extension_of(a.output).empty() && !fs::is_directory(a.output))
      usage_fail("-o {}: with {} inputs the output must be a folder (got a file name)", a.output, files.size());
    std::map<std::string, std::string> by_name;
    for (const std::string& f : files) {
      const std::string name = fs::path(f).stem().string();
      if (auto [it, fresh] = by_name.emplace(name, f); !fresh)
        usage_fail("{} and {} would both write {}.obj: rename one or run them separately", it->second, f, name);
      Job j{f, (fs::path(a.output) / (name + ".obj")).string(), ""};
      if (!a.save_points.empty()) j.points = (fs::path(a.save_points) / (name + ".ply")).string();
      jobs.push_back(j);
    }
    fs::create_directories(a.output);
    if (!a.save_points.empty()) fs::create_directories(a.save_points);
  }
  for (const Job& j : jobs) {
    if (a.samples > 1)
      for (int64_t k = 0; k < a.samples; ++k) cli::check_output_file(sample_path(j.output, k), files, {});
    else
      cli::check_output_file(j.output, files, {});
  }
  if (!a.trace.empty()) {
    if (jobs.size() != 1) usage_fail("--trace {}: one input only (got {})", a.trace, jobs.size());
    cli::check_output_file(a.trace, files, {"jsonl"});
  }
  if (!a.save_points.empty() && single) {
    const std::string ext = extension_of(a.save_points);
    if (ext != "ply" && ext != "xyz") usage_fail("--save-points {}: use a .ply or .xyz file name", a.save_points);
    const fs::path folder = fs::path(a.save_points).parent_path();
    if (!folder.empty() && !fs::is_directory(folder)) fail("--save-points {}: folder {} does not exist", a.save_points, folder.string());
  }
  return jobs;
}

// The reference inference.py's --version defaults, under what the user set explicitly.
void apply_version_preset(GenerateArgs& a) {
  if (a.version.empty()) return;
  const bool nine = a.version == "9bit";
  if (!a.set_sampling) a.sampling = nine ? "fps" : "uniform";
  if (!a.set_decimate) a.decimate = 6000;
  if (!a.set_keep_border) a.keep_border = nine;  // 7-bit: boundary vertices may go
}

// Writes the normalized points the model sees: XYZ text, or a face-less PLY (write_mesh).
// [O(points)]
void write_points(const std::vector<Point3f>& pts, const std::string& path) {
  if (extension_of(path) == "xyz") {
    std::string bytes;
    for (auto& p : pts) bytes += fmt::format("{} {} {}\n", p[0], p[1], p[2]);
    write_file_atomic(path, bytes);
    return;
  }
  Mesh cloud;
  cloud.V.reserve(pts.size());
  for (auto& p : pts) cloud.V.push_back({p[0], p[1], p[2]});
  write_mesh(cloud, path, {{"content", "treemesh generate: the model's input points (normalized)"}});
}

// One --trace line. [O(top-k)]
std::string trace_line(const TraceStep& t) {
  nlohmann::ordered_json j;
  j["sample"] = t.sample;
  j["step"] = t.step;
  j["slot"] = t.slot;
  j["input"] = t.kind == 0 ? "sos" : t.kind == 1 ? "sos2" : "edge";
  j["u"] = t.u;
  j["v"] = t.v;
  j["temperature"] = t.temperature;
  j["eos_bias"] = t.eos_bias;
  nlohmann::ordered_json top = nlohmann::ordered_json::array();
  for (auto& [c, l] : t.z_top) top.push_back({c, l});
  j["z_top"] = top;
  j["stop_logit"] = t.stop_logit;
  j["eos_logit"] = t.eos_logit;
  j["z"] = t.z;
  j["y"] = t.y;
  j["x"] = t.x;
  j["target"] = t.target == kStop ? nlohmann::ordered_json("stop")
                : t.target == kEos ? nlohmann::ordered_json("eos")
                                   : nlohmann::ordered_json(t.target);
  j["resamples"] = t.resamples;
  if (t.rerun) j["rerun"] = true;
  return j.dump() + "\n";
}

nlohmann::ordered_json settings_json(const GenerateArgs& a, const PointInputOptions& pin) {
  nlohmann::ordered_json s;
  s["version"] = a.version.empty() ? nullptr : nlohmann::ordered_json(a.version);
  s["points"] = pin.points;
  s["sampling"] = a.sampling;
  s["decimate"] = a.decimate;
  s["keep_border"] = a.keep_border;
  s["max_faces"] = a.max_faces;
  s["max_steps"] = a.max_steps;
  s["greedy"] = a.sampler.greedy;
  s["ignore_eos"] = a.sampler.ignore_eos;
  s["top_k"] = a.sampler.top_k;
  s["n_eos"] = a.sampler.eos_bias_per_component;
  s["fix_normals"] = !a.no_fix_normals;
  s["keep_frame"] = a.keep_frame;
  s["normalize"] = !a.no_normalize;
  s["samples"] = std::max(a.samples, a.best_of);
  s["best_of"] = a.best_of;
  s["reference_resampling"] = a.reference_resampling;
  s["up"] = a.up.empty() ? nullptr : nlohmann::ordered_json(a.up);
  s["model_up"] = to_string(pin.model_up);
  s["dtype"] = a.model.dtype;
  s["device"] = a.model.device;
  return s;
}

int run_generate(GenerateArgs a) {
  apply_version_preset(a);
  const std::vector<Job> jobs = plan_jobs(a);
  std::string model_file;
  auto loaded = load_cli_model(a.model, a.quiet, &model_file);
  a.model.dtype = decode_dtype(a.model, loaded);  // the settings record what decoding runs
  std::error_code ec;
  const std::string model_hash = fs::is_regular_file(model_file, ec) ? sha256_file(model_file) : "";
  PointInputOptions pin;
  pin.sampling = a.sampling == "fps" ? PointSampling::Fps : PointSampling::Uniform;
  pin.decimate_faces = a.decimate;
  pin.lock_border = a.keep_border;
  pin.seed = a.seed;
  pin.normalize = !a.no_normalize;
  pin.model_up = loaded.config.up;
  pin.input_up = a.up.empty() ? pin.model_up : parse_up_axis(a.up);
  if (!a.quiet && pin.input_up != pin.model_up)
    std::fprintf(stderr, "up: inputs turned from %s up to the model's %s up, results turned back\n", to_string(pin.input_up),
                 to_string(pin.model_up));
  // The reference: 8192 uniform points, or FPS down to 8192 // 2 of 10 x 8192 uniform ones.
  pin.points = a.points > 0 ? a.points : (pin.sampling == PointSampling::Fps ? 4096 : loaded.config.input_points);

  const bool tty = ::isatty(STDERR_FILENO) == 1;
  StopSignals signals;

  int failures = 0;
  for (size_t j = 0; j < jobs.size() && !signals.stopped(); ++j) {
    const Job& job = jobs[j];
    if (jobs.size() > 1 && !a.quiet) std::fprintf(stderr, "[%zu/%zu] %s\n", j + 1, jobs.size(), job.input.c_str());
    InputPoints in = prepare_input_points(job.input, pin);
    if (in.decimated_faces >= 0 && !a.quiet)
      std::fprintf(stderr, "decimate: %lld -> %lld faces%s\n", (long long)in.input_faces, (long long)in.decimated_faces,
                   in.decimated_faces == in.input_faces ? " (already at most the target)" : "");
    if (!job.points.empty()) write_points(in.points, job.points);

    MeshGenerationOptions mo;
    GenerateOptions& opt = mo.generate;
    opt.seed = a.seed;
    opt.samples = a.samples;
    opt.sampling = a.sampler;
    opt.max_faces = a.max_faces;
    opt.max_steps = a.max_steps;
    opt.reference_resampling = a.reference_resampling;
    opt.interrupt = signals.interrupt();
    mo.best_of = a.best_of;
    mo.fix_normals = !a.no_fix_normals;
    mo.keep_frame = a.keep_frame;
    mo.frame = in.frame;
    mo.input_up = pin.input_up, mo.model_up = pin.model_up;
    const int64_t decoded = std::max(a.samples, a.best_of);
    std::string trace;
    if (!a.trace.empty()) opt.trace = [&trace](const TraceStep& t) { trace += trace_line(t); };
    if (!a.quiet) opt.progress = progress_printer(decoded);
    std::vector<GeneratedMesh> results = generate_from_points(*loaded.model, in.points, mo);
    if (!a.quiet && tty) std::fprintf(stderr, "\n");
    if (!a.trace.empty()) write_file_atomic(a.trace, trace);
    if (a.best_of > 0 && !a.quiet && !results.empty())
      std::fprintf(stderr, "best of %lld: sample %lld (seed %llu), chamfer %.5f to the input points\n",
                   (long long)a.best_of, (long long)results[0].sample,
                   (unsigned long long)(a.seed + uint64_t(results[0].sample)), results[0].chamfer_to_points);
    bool wrote = false;
    for (GeneratedMesh& g : results) {
      const int64_t k = g.sample;
      const GenerateResult& r = g.result;
      const Mesh& out = g.mesh;
      const std::string path = a.samples > 1 ? sample_path(job.output, k) : job.output;
      const uint64_t seed = a.seed + uint64_t(k);
      if (out.F.empty()) {
        std::fprintf(stderr, "treemesh: error: %s: no faces generated%s (%lld steps, stopped by %s)\n", job.input.c_str(),
                     decoded > 1 ? fmt::format(" by sample {}", k).c_str() : "", (long long)r.steps,
                     r.stop_reason.c_str());
        continue;
      }
      if (!a.quiet && (g.orient.flipped || g.orient.inverted))
        std::fprintf(stderr, "fix-normals: %lld faces flipped for consistent winding%s\n", (long long)g.orient.flipped,
                     g.orient.inverted ? ", then all inverted (negative volume)" : "");
      MeshMetadata provenance = {{"generator", std::string("treemesh generate ") + kVersion},
                                 {"input", job.input},
                                 {"model", model_file},
                                 {"model_sha256", model_hash.empty() ? "none (not a file)" : model_hash},
                                 {"seed", std::to_string(seed)},
                                 {"stop_reason", r.stop_reason},
                                 {"settings", settings_json(a, pin).dump()}};
      write_mesh(out, path, provenance);
      wrote = true;
      const double tps = double(r.steps) / std::max(1e-9, r.seconds);
      if (a.json) {
        nlohmann::ordered_json s;
        s["input"] = job.input;
        s["output"] = path;
        s["faces"] = out.F.size();
        s["vertices"] = out.V.size();
        s["steps"] = r.steps;
        s["seconds"] = r.seconds;
        s["tokens_per_s"] = tps;
        s["stop_reason"] = r.stop_reason;
        s["interrupted"] = r.interrupted;
        s["model"] = model_file;
        s["model_sha256"] = model_hash.empty() ? nullptr : nlohmann::ordered_json(model_hash);
        s["seed"] = seed;
        if (decoded > 1) s["sample"] = k;
        if (g.chamfer_to_points >= 0) s["chamfer_to_points"] = g.chamfer_to_points;
        s["input_faces"] = in.input_faces;
        s["decimated_faces"] = in.decimated_faces;
        if (!job.points.empty()) s["points_file"] = job.points;
        s["settings"] = settings_json(a, pin);
        std::printf("%s\n", s.dump().c_str());
      } else {
        std::printf("%s: %zu faces, %zu vertices, %lld steps in %.1f s (%.1f tokens/s), stopped by %s\n", path.c_str(),
                    out.F.size(), out.V.size(), (long long)r.steps, r.seconds, tps, r.stop_reason.c_str());
      }
    }
    if (!wrote) {
      if (decoded > 1)
        std::fprintf(stderr, "treemesh: error: %s: none of %lld samples generated faces\n", job.input.c_str(),
                     (long long)decoded);
      ++failures;
    }
    std::fflush(stdout);
  }
  if (int code = signals.code(); code != 0) return code;  // 130 for SIGINT, 143 for SIGTERM
  if (failures > 0) {
    if (jobs.size() == 1) return 1;
    std::fprintf(stderr, "treemesh: error: %d of %zu inputs generated no faces\n", failures, jobs.size());
    return 1;
  }
  return 0;
}

const bool registered = add_command(
    "generate", std::string(full_command_help("generate")), [](CLI::App& sub) {
  auto a = std::make_shared<GenerateArgs>();
  sub.add_option("inputs", a->inputs,
                 "meshes (points are sampled on them), point clouds (.xyz, .xyzn, .xyzrgb, .pts, .npy, .pcd, "
                 ".ply without faces) or folders of them")
      ->required();
  sub.add_option("-o,--output", a->output,
                 "output mesh (.obj, .ply, .glb) for one input; a folder (NAME.obj each) for several")
      ->required();
  add_model_options(sub, a->model, "bf16");
  sub.add_option("--version", a->version,
                 "the reference inference.py's input preparation: 7bit (uniform points, decimate to 6000 faces) "
                 "or 9bit (FPS points, decimate to 6000 faces keeping the border)")
      ->check(CLI::IsMember({"7bit", "9bit"}));
  sub.add_option("--seed", a->seed, "sampling seed (points and tokens)")->capture_default_str();
  sub.add_option("--points", a->points, "input points (default: the model's own, 8192 for the paper weights; 4096 fps)")
      ->check(CLI::Range(int64_t{1}, int64_t{1000000}));
  sub.add_option("--sampling", a->sampling, "uniform (by area) or fps (farthest points of 10x uniform)")
      ->check(CLI::IsMember({"uniform", "fps"}))
      ->each([a](const std::string&) { a->set_sampling = true; })
      ->capture_default_str();
  sub.add_option("--max-faces", a->max_faces, "stop after this many faces (0: no limit)")
      ->check(CLI::Range(int64_t{0}, int64_t{100000000}));
  sub.add_option("--max-steps", a->max_steps, "decoder positions (0: the model's limit, 30000)")
      ->check(CLI::Range(int64_t{0}, int64_t{100000000}));
  sub.add_option("--decimate", a->decimate, "simplify the input mesh to about N faces first (meshoptimizer)")
      ->check(CLI::Range(int64_t{0}, int64_t{100000000}))
      ->each([a](const std::string&) { a->set_decimate = true; });
  sub.add_flag("--keep-border", a->keep_border, "decimation keeps boundary vertices (the reference's 9-bit setting)")
      ->each([a](const std::string&) { a->set_keep_border = true; });
  sub.add_option("--save-points", a->save_points,
                 "write the exact points the model saw (.ply or .xyz; a folder for several inputs)");
  sub.add_option("--up", a->up,
                 "the inputs' up axis, y (most OBJ / glTF files) or z (treemesh's frame); the input is turned to the "
                 "model's up axis (its config: z for treemesh-trained models, y for the published weights) and the "
                 "result back (default: the input is in the model's frame, as the reference assumes)")
      ->check(CLI::IsMember({"y", "z"}));
  sub.add_flag("--no-normalize", a->no_normalize,
               "use the input as given (a cloud's points exactly; a mesh sampled as it stands), as the reference's "
               "generate(pc) does; the model expects coordinates in [-0.5, 0.5]");
  sub.add_flag("--keep-frame", a->keep_frame,
               "map the result back to the input's coordinates (default: the model's normalized frame)");
  add_sampling_options(sub, a->sampler);
  sub.add_flag("--no-fix-normals", a->no_fix_normals,
               "keep the generated winding (default: make it consistent, then outward, as the reference)");
  sub.add_option("--samples", a->samples,
                 "decode N samples (seeds SEED..SEED+N-1, one point cloud) together in one batched decode and write "
                 "each as OUT_k.EXT; each is the mesh --seed SEED+k alone gives for the same points")
      ->check(CLI::Range(int64_t{1}, kDecodeBatchRows));
  sub.add_option("--best-of", a->best_of,
                 "decode N samples together (as --samples) and write only the one closest to the input points "
                 "(Chamfer distance, the paper's best-of-N)")
      ->check(CLI::Range(int64_t{1}, kDecodeBatchRows))
      ->excludes("--samples");
  sub.add_option("--trace", a->trace,
                 "write every step (input, the top-k raw z logits, the STOP and EOS logits, the draw, the target) "
                 "as JSON lines to FILE (.jsonl)");
  sub.add_flag("--reference-resampling", a->reference_resampling,
               "re-sample a duplicate face (empty stack) as the reference does: decode the same input again on the "
               "cache that holds it and keep both entries (docs/model.md)");
  sub.add_flag("--json", a->json, "print one JSON summary per input on stdout instead of the summary line");
  sub.add_flag("--quiet,-q", a->quiet, "no progress line");
  return [a] { return run_generate(*a); };
});

}  // namespace
}  // namespace treemesh::cli
