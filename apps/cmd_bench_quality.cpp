// treemesh bench-quality: for each reference mesh, builds the baselines (and picks up the
// treemesh generations from --pred-dir, written by the generator), evaluates everything, and
// writes a report folder: report.md, report.json, meshes/, renders/, view/, index.html.
// Resumable: meshes already in meshes/ are reused.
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
        std::string out, pred_dir, baselines = "decimate,poisson,hull";
        int64_t faces = 0, points = 100000;
      };
      auto a = std::make_shared<Args>();
      sub.add_option("refs", a->refs, "reference meshes")->required();
      sub.add_option("--out", a->out, "report folder")->required();
      sub.add_option("--pred-dir", a->pred_dir, "generated meshes NAME.obj (method 'treemesh'), e.g. from treemesh generate");
      sub.add_option("--baselines", a->baselines, "comma-separated: decimate,poisson,ball-pivot,hull")->capture_default_str();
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
          for (BaselineKind k : kinds) {
            fs::path path = out / "meshes" / (name + "." + to_string(k) + ".obj");
            Mesh m;
            if (fs::exists(path)) {
              m = read_mesh(path.string());
            } else {
              m = run_baseline(k, ref, {.faces = a->faces});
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
