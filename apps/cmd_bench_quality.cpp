// treemesh bench-quality: for each reference mesh, builds the baselines (and picks up the
// treemesh generations from --pred-dir, written by the generator), evaluates everything, and
// writes a report folder: report.md, report.json, meshes/, renders/, view/, index.html.
// Resumable: meshes already in meshes/ are reused.
#include <cstdlib>
#include <fmt/format.h>
#include <cstdio>
#include <filesystem>
#include <sstream>

#include "command.hpp"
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

const bool registered = cli::add_command(
    "bench-quality", "baselines + generations vs references: report folder with tables, renders, pages",
    [](CLI::App& sub) {
      struct Args {
        std::vector<std::string> refs;
        std::string out, pred_dir, model, gen_args, baselines = "decimate,poisson,hull";
        int64_t faces = 0, points = 100000;
        int samples = 1;
        uint64_t seed = 0;
        bool best_of_n = false;
      };
      auto a = std::make_shared<Args>();
      sub.add_option("refs", a->refs, "reference meshes")->required();
      sub.add_option("--out", a->out, "report folder")->required();
      sub.add_option("--pred-dir", a->pred_dir, "generated meshes NAME.obj (method 'treemesh'), e.g. from treemesh generate");
      sub.add_option("--baselines", a->baselines, "comma-separated: decimate,poisson,ball-pivot,hull")->capture_default_str();
      sub.add_option("--model", a->model, "generate with this model (treemesh generate, one process per sample)");
      sub.add_option("--gen-args", a->gen_args, "extra options for treemesh generate, e.g. \"--max-faces 2000 --paper\"");
      sub.add_option("--samples", a->samples, "generations per mesh (seeds SEED..SEED+N-1)")->capture_default_str();
      sub.add_option("--seed", a->seed, "first seed")->capture_default_str();
      sub.add_flag("--best-of-n", a->best_of_n, "keep only the generation with the lowest CD (the paper's best-of-N)");
      sub.add_option("--faces", a->faces, "face budget (default: each reference's face count)");
      sub.add_option("--points", a->points, "Chamfer samples per mesh")->capture_default_str();
      return [a] {
        std::vector<BaselineKind> kinds;
        std::stringstream list(a->baselines);
        for (std::string k; std::getline(list, k, ',');)
          if (!k.empty()) kinds.push_back(parse_baseline_kind(k));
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
            if (fs::exists(p)) candidates.push_back({"treemesh", read_mesh(p.string())});
            else std::fprintf(stderr, "  no generation %s\n", p.string().c_str());
          }
          if (!a->model.empty()) {
            // Each generation is its own `treemesh generate` process (the model lives in the
            // LibTorch half); existing outputs are reused, so an interrupted run resumes.
            std::vector<NamedMesh> gens;
            for (int k = 0; k < a->samples; ++k) {
              fs::path g = out / "meshes" / fmt::format("{}.treemesh.s{}.obj", name, a->seed + k);
              if (!fs::exists(g)) {
                std::string cmd = fmt::format("'{}' generate '{}' -o '{}' --model '{}' --seed {} -q {}",
                                              fs::read_symlink("/proc/self/exe").string(), a->refs[i], g.string(),
                                              a->model, a->seed + k, a->gen_args);
                if (std::system(cmd.c_str()) != 0) fail("{}: generation failed: {}", a->refs[i], cmd);
              }
              gens.push_back({a->samples == 1 ? std::string("treemesh") : fmt::format("treemesh.s{}", a->seed + k),
                              read_mesh(g.string())});
            }
            if (a->best_of_n && gens.size() > 1) {
              size_t best = 0;
              double best_cd = 1e300;
              for (size_t k = 0; k < gens.size(); ++k) {
                double cd = evaluate_pair(gens[k].mesh, ref, {.points = a->points}).chamfer;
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
            Mesh m;
            if (fs::exists(path)) {
              m = read_mesh(path.string());
            } else {
              m = run_baseline(k, ref, {.faces = budget});
              write_mesh(m, path.string());
            }
            candidates.push_back({to_string(k), std::move(m)});
          }
          EvalOptions opt{.points = a->points};
          for (auto& c : candidates) {
            PairMetrics m = evaluate_pair(c.mesh, ref, opt);
            rows.push_back({name, c.name, "", a->refs[i], m});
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
            auto panels = comparison_panels(candidates, NamedMesh{name, ref}, {}, {.points = 20000});
            write_file_atomic((out / "view" / (name + ".html")).string(), make_view_page(name, panels, script));
          }
        }
        nlohmann::json j = rows_to_json(rows);
        std::string md = rows_to_markdown(rows);
        write_file_atomic((out / "report.json").string(), j.dump(2) + "\n");
        write_file_atomic((out / "report.md").string(), md);
        write_file_atomic((out / "index.html").string(), make_gallery_page("treemesh bench-quality", gallery));
        std::fputs(md.c_str(), stdout);
        return 0;
      };
    });
}  // namespace
