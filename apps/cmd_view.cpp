// treemesh view: a self-contained HTML page (no server) showing meshes side by side with one
// orbit camera, or a gallery of thumbnails for a folder of meshes.
#include <algorithm>
#include <cstdio>
#include <filesystem>

#include "options.hpp"
#include "command.hpp"
#include "treemesh/mesh/formats/format_table.hpp"
#include "treemesh/mesh/formats/point_cloud.hpp"
#include "treemesh/error.hpp"
#include "treemesh/mesh/sampling.hpp"
#include "treemesh/eval/comparison.hpp"
#include "treemesh/eval/pairs.hpp"
#include "treemesh/eval/render.hpp"
#include "treemesh/eval/view_page.hpp"
#include "treemesh/mesh/io.hpp"

namespace {
using namespace treemesh;
using namespace treemesh::eval;
namespace fs = std::filesystem;

const bool registered = cli::add_command(
    "view", "write an HTML page showing meshes side by side (or a gallery of a folder)", [](CLI::App& sub) {
      struct Args {
        std::vector<std::string> meshes;
        std::string ref, points, out, gallery, title, up = "z";
        int64_t sample = 8192;
      };
      auto a = std::make_shared<Args>();
      sub.add_option("meshes", a->meshes, "meshes to show");
      sub.add_option("--ref", a->ref, "reference mesh: shown first; others get metrics and flipped faces in red");
      sub.add_option("--points", a->points, "point cloud to show (.ply without faces, .xyz, .pts, .npy, .pcd; or any mesh: sampled by area)");
      sub.add_option("--sample", a->sample, "points sampled when --points names a mesh")
          ->check(CLI::Range(int64_t{1}, int64_t{10000000}))
          ->capture_default_str();
      sub.add_option("--gallery", a->gallery, "folder: a page of rendered thumbnails of every mesh in it");
      sub.add_option("--title", a->title, "page title");
      sub.add_option("-o,--out", a->out, "output HTML")->required();
      sub.add_option("--up", a->up, "the meshes' up axis: z (treemesh's meshes, game formats) or y (most OBJ / glTF files)")
          ->check(CLI::IsMember({"y", "z"}))
          ->capture_default_str();
      return [a] {
        std::vector<std::string> inputs = a->meshes;
        for (const std::string* p : {&a->ref, &a->points})
          if (!p->empty()) inputs.push_back(*p);
        cli::check_output_file(a->out, inputs, {"html", "htm"});
        const UpAxis up = parse_up_axis(a->up);
        auto read_up = [up](const std::string& path) {
          Mesh m = read_mesh(path);
          turn_z_up(m, up);
          return m;
        };
        if (!a->gallery.empty()) {
          std::vector<fs::path> files;
          for (auto& e : fs::recursive_directory_iterator(a->gallery)) {
            if (e.is_regular_file() && is_surface_file(e.path().string())) files.push_back(e.path());
          }
          std::sort(files.begin(), files.end());
          if (files.empty()) fail("{}: no meshes ({}) in this folder", a->gallery, extensions_list(/*surfaces_only=*/true));
          std::vector<GalleryEntry> entries;
          for (auto& f : files) {
            Mesh m = read_up(f.string());
            GalleryEntry e{.name = fs::relative(f, a->gallery).string(), .png = encode_png(render_mesh(m, {.size = 320}))};
            e.legend = {{"faces", m.F.size()}};
            entries.push_back(std::move(e));
          }
          write_file_atomic(a->out, make_gallery_page(a->title.empty() ? a->gallery : a->title, entries));
          std::printf("gallery of %zu meshes -> %s\n", entries.size(), a->out.c_str());
          return 0;
        }
        if (a->meshes.empty() && a->ref.empty()) fail("view needs at least one mesh (or --gallery DIR)");
        std::string script = load_viewer_script();
        std::vector<NamedMesh> meshes;
        for (auto& p : a->meshes) meshes.push_back({fs::path(p).filename().string(), read_up(p)});
        std::optional<NamedMesh> ref;
        if (!a->ref.empty()) ref = NamedMesh{fs::path(a->ref).filename().string(), read_up(a->ref)};
        std::vector<Vec3> points;
        if (!a->points.empty()) {
          if (is_point_cloud_file(a->points)) {  // the readers `generate` uses
            for (const Point3f& p : read_point_cloud(a->points)) points.push_back({p[0], p[1], p[2]});
            turn_z_up(points, up);
          } else {
            points = sample_surface_points(read_up(a->points), a->sample, 1);
          }
        }
        auto panels = comparison_panels(meshes, ref, points, EvalOptions{});  // the same samples as `treemesh eval`: one pair, one number
        std::string title = a->title.empty() ? "treemesh view" : a->title;
        write_file_atomic(a->out, make_view_page(title, panels, script));
        std::printf("%zu panels -> %s\n", panels.size(), a->out.c_str());
        return 0;
      };
    });
}  // namespace
