// treemesh complete PARTIAL --points CLOUD -o OUT: the partial mesh's faces kept exactly and
// the rest generated from the full object's point cloud (nn/complete.hpp).
// treemesh remesh MESH --region FACES | --box ... -o OUT: a region's faces regenerated, the
// rest kept exactly. Both write atomically, report the seam, and on SIGINT / SIGTERM write
// what exists and exit 130 / 143.
#include <unistd.h>

#include <cstdio>
#include <fstream>
#include <sstream>

#include <nlohmann/json.hpp>

#include "command.hpp"
#include "full_commands.hpp"
#include "model_cli_util.hpp"
#include "options.hpp"
#include "treemesh/error.hpp"
#include "treemesh/mesh/formats/format_table.hpp"
#include "treemesh/mesh/io.hpp"
#include "treemesh/mesh/region.hpp"
#include "treemesh/nn/complete.hpp"
#include "treemesh/model/point_input.hpp"
#include "treemesh/version.hpp"

namespace treemesh::cli {
namespace {

struct CompleteArgs {
  std::string input, points_file, output, up, region, box;
  ModelArgs model;
  uint64_t seed = 0;
  int64_t point_count = 0, max_faces = 0, max_steps = 0, samples = 1;
  bool no_normalize = false, json = false, quiet = false;
  SamplingParams sampler;
};

// --region: "0-99,250" or "@FILE" (indices separated by commas, spaces or newlines).
std::vector<uint8_t> parse_region(const std::string& spec, int64_t faces) {
  std::string list = spec;
  if (!spec.empty() && spec[0] == '@') {
    std::ifstream in(spec.substr(1));
    if (!in) fail("--region {}: cannot read the file", spec);
    std::stringstream ss;
    ss << in.rdbuf();
    list.clear();
    for (char c : ss.str()) {
      const bool sep = c == ',' || c == ' ' || c == '\n' || c == '\r' || c == '\t';
      if (!sep) list += c;
      else if (!list.empty() && list.back() != ',') list += ',';
    }
    if (!list.empty() && list.back() == ',') list.pop_back();
  }
  return faces_from_list(list, faces);
}

std::vector<uint8_t> parse_box(const std::string& spec, const Mesh& m) {
  std::vector<double> v;
  std::stringstream ss(spec);
  std::string item;
  while (std::getline(ss, item, ',')) {
    try {
      size_t used = 0;
      v.push_back(std::stod(item, &used));
      if (used != item.size()) throw std::invalid_argument(item);
    } catch (const std::exception&) {
      usage_fail("--box {}: '{}' is not a number", spec, item);
    }
  }
  if (v.size() != 6) usage_fail("--box {}: six numbers XMIN,YMIN,ZMIN,XMAX,YMAX,ZMAX (got {})", spec, v.size());
  for (int k = 0; k < 3; ++k)
    if (v[size_t(k)] > v[size_t(k) + 3]) usage_fail("--box {}: the minimum of axis {} is above its maximum", spec, k);
  return faces_in_box(m, {v[0], v[1], v[2]}, {v[3], v[4], v[5]});
}

int run_completion(CompleteArgs a, bool remesh) {
  const char* cmd = remesh ? "remesh" : "complete";
  if (std::string problem = mesh_output_format_problem(a.output); !problem.empty()) throw UsageError(problem);
  check_mesh_output_path(a.output);
  std::vector<std::string> inputs{a.input};
  if (!a.points_file.empty()) inputs.push_back(a.points_file);
  for (int64_t k = 0; k < a.samples; ++k) check_output_file(a.samples > 1 ? sample_path(a.output, k) : a.output, inputs, {});
  const Mesh mesh = read_mesh(a.input);
  if (mesh.F.empty()) fail("{}: the mesh has no faces", a.input);
  std::vector<uint8_t> region;
  if (remesh) {
    if (a.region.empty() == a.box.empty()) usage_fail("remesh: give the region as --region FACES or --box (one of them)");
    region = a.region.empty() ? parse_box(a.box, mesh) : parse_region(a.region, int64_t(mesh.F.size()));
  }

  std::string model_file;
  auto loaded = load_cli_model(a.model, a.quiet, &model_file);
  PointInputOptions pin;
  pin.seed = a.seed;
  pin.normalize = !a.no_normalize;
  pin.model_up = loaded.config.up;
  pin.input_up = a.up.empty() ? pin.model_up : parse_up_axis(a.up);
  pin.points = a.point_count > 0 ? a.point_count : loaded.config.input_points;
  // complete: the cloud (or a full mesh) named by --points; remesh: the mesh itself
  InputPoints in = remesh && a.points_file.empty() ? prepare_mesh_points(mesh, pin)
                                                   : prepare_input_points(a.points_file, pin);
  auto points = torch::from_blob(in.points.data(), {int64_t(in.points.size()), 3}, torch::kFloat).clone();

  StopSignals signals;
  CompletionOptions opt;
  opt.frame = in.frame;
  opt.input_up = pin.input_up, opt.model_up = pin.model_up;
  GenerateOptions& g = opt.generate;
  g.seed = a.seed;
  g.samples = a.samples;
  g.sampling = a.sampler;
  g.max_faces = a.max_faces;
  g.max_steps = a.max_steps;
  g.interrupt = signals.interrupt();
  if (!a.quiet) g.progress = progress_printer(a.samples);
  std::vector<CompletionSample> results =
      remesh ? remesh_region(*loaded.model, mesh, region, points, opt) : complete_mesh(*loaded.model, mesh, points, opt);
  if (!a.quiet && ::isatty(STDERR_FILENO) == 1) std::fprintf(stderr, "\n");

  for (size_t k = 0; k < results.size(); ++k) {
    const CompletionSample& s = results[k];
    const JoinedMesh& j = s.joined;
    const std::string path = a.samples > 1 ? sample_path(a.output, int64_t(k)) : a.output;
    nlohmann::ordered_json seam;
    seam["open_edges"] = j.seam.open_edges;
    seam["joined"] = j.seam.joined;
    seam["still_open"] = j.seam.still_open;
    seam["misoriented"] = j.seam.misoriented;
    seam["non_manifold_edges"] = j.seam.non_manifold;
    MeshMetadata provenance = {{"generator", fmt::format("treemesh {} {}", cmd, kVersion)},
                               {"input", a.input},
                               {"points", remesh && a.points_file.empty() ? a.input : a.points_file},
                               {"model", model_file},
                               {"seed", std::to_string(a.seed + k)},
                               {"stop_reason", s.result.stop_reason},
                               {"seam", seam.dump()}};
    write_mesh(j.mesh, path, provenance);
    const int64_t generated = s.result.steps - s.result.forced_steps;
    const double tps = double(generated) / std::max(1e-9, s.result.seconds);
    if (a.json) {
      nlohmann::ordered_json o;
      o["input"] = a.input;
      o["output"] = path;
      o["kept_faces"] = j.kept_faces;
      o["new_faces"] = j.new_faces;
      o["dropped_faces"] = j.dropped_faces;
      o["forced_steps"] = s.result.forced_steps;
      o["steps"] = s.result.steps;
      o["seconds"] = s.result.seconds;
      o["tokens_per_s"] = tps;
      o["stop_reason"] = s.result.stop_reason;
      o["seed"] = a.seed + k;
      o["seam"] = seam;
      std::printf("%s\n", o.dump().c_str());
    } else {
      std::printf("%s: %lld faces kept, %lld new (%lld generated faces dropped), %lld forced + %lld generated steps in "
                  "%.1f s (%.1f tokens/s), stopped by %s\n",
                  path.c_str(), (long long)j.kept_faces, (long long)j.new_faces, (long long)j.dropped_faces,
                  (long long)s.result.forced_steps, (long long)generated, s.result.seconds, tps,
                  s.result.stop_reason.c_str());
      std::printf("seam: %lld of %lld open edges joined, %lld still open, %lld joined with flipped winding, %lld "
                  "non-manifold edges%s\n",
                  (long long)j.seam.joined, (long long)j.seam.open_edges, (long long)j.seam.still_open,
                  (long long)j.seam.misoriented, (long long)j.seam.non_manifold,
                  j.seam.manifold() ? "" : " (not manifold)");
    }
    if (!j.seam.manifold() && !a.quiet)
      std::fprintf(stderr,
                   "treemesh: warning: %s: the result is not manifold (%lld seam edges joined with flipped winding, "
                   "%lld edges with three or more faces)\n",
                   path.c_str(), (long long)j.seam.misoriented, (long long)j.seam.non_manifold);
  }
  std::fflush(stdout);
  return signals.code();
}

void add_common(CLI::App& sub, CompleteArgs& a) {
  sub.add_option("-o,--output", a.output, "output mesh (.obj, .ply, .glb); with --samples N, OUT_k.EXT each")
      ->required();
  add_model_options(sub, a.model, "bf16");
  sub.add_option("--seed", a.seed, "sampling seed (points and tokens)")->capture_default_str();
  sub.add_option("--point-count", a.point_count, "points the model sees (default: the model's own)")
      ->check(CLI::Range(int64_t{1}, int64_t{1000000}));
  sub.add_option("--samples", a.samples, "decode N samples (seeds SEED..SEED+N-1) together, written as OUT_k.EXT")
      ->check(CLI::Range(int64_t{1}, kDecodeBatchRows));
  sub.add_option("--max-faces", a.max_faces, "stop once the mesh (kept faces included) has this many (0: no limit)")
      ->check(CLI::Range(int64_t{0}, int64_t{100000000}));
  sub.add_option("--max-steps", a.max_steps, "decoder positions, the forced ones included (0: the model's limit)")
      ->check(CLI::Range(int64_t{0}, int64_t{100000000}));
  sub.add_option("--up", a.up, "the inputs' up axis, y or z (default: the model's)")->check(CLI::IsMember({"y", "z"}));
  sub.add_flag("--no-normalize", a.no_normalize,
               "use the points and the mesh as given (already in the model's [-0.5, 0.5] frame)");
  add_sampling_options(sub, a.sampler);
  sub.add_flag("--json", a.json, "print one JSON summary per sample on stdout");
  sub.add_flag("--quiet,-q", a.quiet, "no progress line");
}

const bool registered_complete = add_command(
    "complete", std::string(full_command_help("complete")), [](CLI::App& sub) {
      auto a = std::make_shared<CompleteArgs>();
      sub.add_option("partial", a->input, "the partial mesh: its faces are kept exactly")->required();
      sub.add_option("--points", a->points_file,
                     "the whole object: a point cloud, or a mesh whose surface is sampled; the partial mesh must be in "
                     "its frame")
          ->required();
      add_common(sub, *a);
      return [a] { return run_completion(*a, false); };
    });

const bool registered_remesh = add_command(
    "remesh", std::string(full_command_help("remesh")), [](CLI::App& sub) {
      auto a = std::make_shared<CompleteArgs>();
      sub.add_option("mesh", a->input, "the mesh: faces outside the region are kept exactly")->required();
      sub.add_option("--region", a->region,
                     "the faces to regenerate: indices and ranges (0-99,250) or @FILE of indices");
      sub.add_option("--box", a->box,
                     "the faces to regenerate: those whose centroid is in XMIN,YMIN,ZMIN,XMAX,YMAX,ZMAX (the mesh's "
                     "coordinates)");
      sub.add_option("--points", a->points_file, "condition on this cloud instead of points sampled on the mesh");
      add_common(sub, *a);
      return [a] { return run_completion(*a, true); };
    });

}  // namespace
}  // namespace treemesh::cli
