// treemesh bench quality: for each reference mesh, builds the baselines (and picks up the
// treemesh generations from --pred-dir, or runs `treemesh generate` with --model), evaluates
// everything, and writes a report folder: report.md, report.json, meshes/, renders/, view/,
// index.html. Resumable: meshes already in meshes/ are reused.
#include <algorithm>
#include <fmt/format.h>

#include <cstdio>
#include <filesystem>
#include <sstream>

#include "command.hpp"
#include "full_commands.hpp"
#include "options.hpp"
#include "treemesh/util/install_paths.hpp"
#include "treemesh/util/subprocess.hpp"
#include "treemesh/error.hpp"
#include "treemesh/eval/baselines.hpp"
#include "treemesh/eval/comparison.hpp"
#include "treemesh/eval/render.hpp"
#include "treemesh/eval/report.hpp"
#include "treemesh/eval/view_page.hpp"
#include "treemesh/mesh/io.hpp"

namespace {
using namespace treemesh;
using namespace treemesh::eval;
namespace fs = std::filesystem;

// Splits --gen-args at white space into separate arguments. There is no shell to remove
// quotes or backslashes, so those are refused rather than passed on literally. [O(n)]
std::vector<std::string> split_gen_args(const std::string& s) {
  if (s.find_first_of("'\"\\") != std::string::npos)
    fail("--gen-args {}: quotes and backslashes are not supported (the options are split at white space)", s);
  std::istringstream in(s);
  std::vector<std::string> words;
  for (std::string w; in >> w;) words.push_back(w);
  return words;
}

// Runs `treemesh generate REF -o OUT --model MODEL --seed SEED -q EXTRA...` as a child process
// (the model lives in the LibTorch half of the program; one process per sample). The child
// writes to a temporary name that is renamed on success, so a failed or interrupted
// generation is never picked up as finished when the run resumes. Its stdout (the summary
// line) is passed on to our stderr as progress; its stderr passes through. [O(generation)]
// One `treemesh generate` process for outs.size() seeds from `seed` on: several go through
// `--samples N` (one batched decode, one point cloud), written as OUT_k and renamed. [one process]
void run_generate(const std::string& self, const std::string& ref, const std::vector<fs::path>& outs,
                  const std::string& model, uint64_t seed, const std::vector<std::string>& extra) {
  const fs::path& out = outs.front();
  const fs::path tmp = out.parent_path() / (".tmp-" + out.filename().string());
  std::vector<std::string> argv = {self, "generate", ref, "-o", tmp.string(), "--seed", std::to_string(seed), "-q"};
  if (outs.size() > 1) argv.insert(argv.end(), {"--samples", std::to_string(outs.size())});
  if (!model.empty()) argv.insert(argv.end(), {"--model", model});  // else generate's default model
  argv.insert(argv.end(), extra.begin(), extra.end());
  // generate --samples N writes TMP_k.EXT
  auto written = [&](size_t k) {
    return outs.size() == 1 ? tmp
                            : tmp.parent_path() / (tmp.stem().string() + "_" + std::to_string(k) + tmp.extension().string());
  };
  const CommandResult r = run_command(argv, "", /*capture=*/true);
  std::istringstream lines(r.output);
  for (std::string line; std::getline(lines, line);) std::fprintf(stderr, "  %s\n", line.c_str());
  if (r.status != 0) {
    std::error_code ec;
    for (size_t k = 0; k < outs.size(); ++k) fs::remove(written(k), ec);
    std::string cmd;
    for (auto& w : argv) cmd += (cmd.empty() ? "" : " ") + shell_quote(w);
    fail("{}: generation failed with exit status {}: {}", ref, r.status, cmd);
  }
  for (size_t k = 0; k < outs.size(); ++k) fs::rename(written(k), outs[k]);
}

struct Args {
  std::vector<std::string> refs;
  std::string out, pred_dir, model, gen_args, baselines = "decimate,poisson,hull", normalize = "generation";
  int64_t faces = 0, points = EvalOptions{}.points;
  int samples = 1;
  uint64_t seed = 0;
  bool best_of_n = false;
};

cli::Runner setup_bench_quality(CLI::App& sub) {
  auto a = std::make_shared<Args>();
  sub.add_option("refs", a->refs, "reference meshes")->required();
  sub.add_option("--out", a->out, "report folder")->required();
  sub.add_option("--pred-dir", a->pred_dir, "generated meshes NAME.obj (method 'treemesh'), e.g. from treemesh generate");
  sub.add_option("--baselines", a->baselines, "comma-separated: decimate,poisson,ball-pivot,hull")->capture_default_str();
  sub.add_option("--model", a->model, "generate with this model (treemesh generate, one process per sample); without --model and --pred-dir: the default model");
  sub.add_option("--gen-args", a->gen_args,
                 "extra options for treemesh generate, split at white space, e.g. \"--max-faces 2000 --paper\"");
  sub.add_option("--samples", a->samples,
                 "generations per mesh (seeds SEED..SEED+N-1, decoded together by generate --samples, 16 at a time)")
      ->check(CLI::Range(1, 10000))
      ->capture_default_str();
  sub.add_option("--seed", a->seed, "first seed")->capture_default_str();
  sub.add_flag("--best-of-n", a->best_of_n, "keep only the generation with the lowest CD (the paper's best-of-N)");
  sub.add_option("--faces", a->faces, "face budget (default: each reference's face count)");
  cli::add_metric_points_option(sub, a->points);
  sub.add_option("--normalize", a->normalize,
                 "generation (the paper's: reference normalized, meshes as made) | independent | reference | none; "
                 "report.json also gives the independent numbers")
      ->capture_default_str();
  return [a] {
    const EvalOptions opt{.points = a->points, .normalization = parse_normalization(a->normalize)};
    std::vector<BaselineKind> kinds;
    std::stringstream list(a->baselines);
    for (std::string k; std::getline(list, k, ',');)
      if (!k.empty()) kinds.push_back(parse_baseline_kind(k));
    const std::vector<std::string> gen_args = split_gen_args(a->gen_args);
    // Generations come from --model, or from the default model when no --pred-dir is given.
    const bool generate = !a->model.empty() || a->pred_dir.empty();
    const std::string self = executable_path();
    fs::path out(a->out);
    for (const char* d : {"meshes", "renders", "view"}) fs::create_directories(out / d);
    std::string script;
    try {
      script = load_viewer_script();
    } catch (const Error& e) {
      std::fprintf(stderr, "note: no view pages: %s\n", e.what());
    }
    std::vector<EvalRow> rows;
    std::vector<GalleryEntry> gallery;
    for (size_t i = 0; i < a->refs.size(); ++i) {
      std::string name = fs::path(a->refs[i]).stem().string();
      std::fprintf(stderr, "[%zu/%zu] %s\n", i + 1, a->refs.size(), name.c_str());
      Mesh ref = read_mesh(a->refs[i]);
      std::vector<NamedMesh> candidates;
      if (!a->pred_dir.empty()) {
        fs::path p = fs::path(a->pred_dir) / (name + ".obj");
        if (fs::exists(p)) candidates.push_back({"treemesh", read_mesh(p.string()), p.string()});
        else std::fprintf(stderr, "  no generation %s\n", p.string().c_str());
      }
      if (generate) {
        // Existing outputs are reused, so an interrupted run resumes.
        // Several seeds decode together, kMaxBatch per process (generate --samples: one
        // point cloud, sampled with the batch's first seed).
        constexpr int kMaxBatch = 16;
        std::vector<fs::path> paths;
        for (int k = 0; k < a->samples; ++k)
          paths.push_back(out / "meshes" / fmt::format("{}.treemesh.s{}.obj", name, a->seed + k));
        for (int k0 = 0; k0 < a->samples; k0 += kMaxBatch) {
          const std::vector<fs::path> batch(paths.begin() + k0, paths.begin() + std::min(a->samples, k0 + kMaxBatch));
          if (!std::all_of(batch.begin(), batch.end(), [](const fs::path& p) { return fs::exists(p); }))
            run_generate(self, a->refs[i], batch, a->model, a->seed + uint64_t(k0), gen_args);
        }
        std::vector<NamedMesh> gens;
        for (int k = 0; k < a->samples; ++k)
          gens.push_back({a->samples == 1 ? std::string("treemesh") : fmt::format("treemesh.s{}", a->seed + k),
                          read_mesh(paths[k].string()), paths[k].string()});
        if (a->best_of_n && gens.size() > 1) {
          size_t best = 0;
          double best_cd = 1e300;
          for (size_t k = 0; k < gens.size(); ++k) {
            double cd = evaluate_pair(gens[k].mesh, ref, opt).chamfer;
            if (cd < best_cd) best_cd = cd, best = k;
          }
          NamedMesh b = std::move(gens[best]);
          b.name = fmt::format("treemesh best-of-{}", gens.size());
          gens.clear();
          gens.push_back(std::move(b));
        }
        for (auto& g : gens) candidates.push_back(std::move(g));
      }
      // Baselines get the generated mesh's face count (the "same face count"),
      // unless --faces is given; with no generation, the reference's.
      const int64_t budget = a->faces > 0 ? a->faces
                             : candidates.empty() ? 0
                                                  : static_cast<int64_t>(candidates.front().mesh.F.size());
      for (BaselineKind k : kinds) {
        fs::path path = out / "meshes" /
                        (budget > 0 ? fmt::format("{}.{}.f{}.obj", name, to_string(k), budget)
                                    : name + "." + to_string(k) + ".obj");
        // Measured as read back from the file, so that a fresh run, a resumed one and
        // `treemesh eval` on the recorded path give the same numbers.
        if (!fs::exists(path)) write_mesh(run_baseline(k, ref, {.faces = budget}), path.string());
        Mesh m = read_mesh(path.string());
        candidates.push_back({to_string(k), std::move(m), path.string()});
      }
      for (auto& c : candidates) {
        PairMetrics m = evaluate_pair(c.mesh, ref, opt);
        EvalRow row{name, c.name, c.path, a->refs[i], m};
        if (opt.normalization != Normalization::Independent) {
          EvalOptions other = opt;
          other.normalization = Normalization::Independent;
          row.other_frames.push_back(evaluate_pair(c.mesh, ref, other));
        }
        rows.push_back(std::move(row));
        write_file_atomic((out / "renders" / (name + "." + c.name + ".png")).string(),
                          encode_png(render_mesh(c.mesh, {.size = 400})));
        GalleryEntry e{.name = name + " / " + c.name, .png = encode_png(render_mesh(c.mesh, {.size = 280}))};
        e.link = script.empty() ? "" : "view/" + name + ".html";
        e.legend = {{"faces", m.pred.faces}, {"CD", m.chamfer}, {"NC", m.nc}, {"|NC|", m.abs_nc}};
        gallery.push_back(std::move(e));
      }
      GalleryEntry r{.name = name + " / reference", .png = encode_png(render_mesh(ref, {.size = 280}))};
      r.legend = {{"faces", ref.F.size()}};
      gallery.push_back(std::move(r));
      if (!script.empty()) {
        auto panels = comparison_panels(candidates, NamedMesh{name, ref}, {}, opt);  // the report's numbers
        write_file_atomic((out / "view" / (name + ".html")).string(), make_view_page(name, panels, script));
      }
    }
    nlohmann::json j = rows_to_json(rows);
    std::string md = rows_to_markdown(rows);
    write_file_atomic((out / "report.json").string(), j.dump(2) + "\n");
    write_file_atomic((out / "report.md").string(), md);
    write_file_atomic((out / "index.html").string(), make_gallery_page("treemesh bench quality", gallery));
    std::fputs(md.c_str(), stdout);
    return 0;
  };
}

const bool registered = cli::add_command(
    "bench quality", std::string(cli::full_command_help("bench quality")),
    setup_bench_quality);

// The old spelling, hidden from --help; kept so that existing scripts keep working.
const bool deprecated_registered = cli::add_command(
    "bench-quality", "deprecated spelling of `bench quality`", [](CLI::App& sub) {
      sub.group("");
      cli::Runner run = setup_bench_quality(sub);
      return [run] {
        std::fprintf(stderr, "note: `treemesh bench-quality` is deprecated; use `treemesh bench quality`\n");
        return run();
      };
    });
}  // namespace
