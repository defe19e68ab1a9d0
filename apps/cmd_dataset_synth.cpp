// `treemesh dataset synth`: procedural low-poly meshes (synth.hpp) as mesh files, and a
// gallery of every family.
#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <map>

#include <nlohmann/json.hpp>

#include "command.hpp"
#include "options.hpp"
#include "treemesh/data/synth.hpp"
#include "treemesh/eval/render.hpp"
#include "treemesh/eval/view_page.hpp"
#include "treemesh/mesh/io.hpp"
#include "treemesh/mesh/quantize.hpp"

namespace fs = std::filesystem;

namespace treemesh {
namespace {

struct SynthArgs {
  std::string families = "all", out, gallery;
  int64_t count = 0;  // per family
  uint64_t first_seed = 0;
  bool held_out = false;
  int columns = 6;
};

// Rows of thumbnails, one row per family. [O(rows * columns * size^2)]
eval::Image tile(const std::vector<eval::Image>& cells, int columns, int size) {
  const int rows = int((cells.size() + size_t(columns) - 1) / size_t(columns));
  eval::Image out{columns * size, rows * size, {}};
  out.rgb.assign(size_t(out.width) * size_t(out.height) * 3, 255);
  for (size_t k = 0; k < cells.size(); ++k) {
    const int x0 = int(k % size_t(columns)) * size, y0 = int(k / size_t(columns)) * size;
    for (int y = 0; y < size; ++y)
      std::copy_n(cells[k].rgb.begin() + long(y) * size * 3, size * 3,
                  out.rgb.begin() + (long(y0 + y) * out.width + x0) * 3);
  }
  return out;
}

int run_synth(const SynthArgs& a) {
  const std::vector<SynthFamily> families = parse_synth_families(a.families);
  const uint64_t first = a.held_out ? kSynthHeldOutSeed + a.first_seed : a.first_seed;
  if (a.out.empty() && a.gallery.empty()) cli::usage_fail("dataset synth: give --out DIR, --gallery FILE, or both");
  if (!a.gallery.empty()) cli::check_output_file(a.gallery, {}, {"html", "png"});
  if (!a.out.empty()) {
    if (a.count <= 0) cli::usage_fail("dataset synth: --out needs --count N (meshes per family)");
    fs::create_directories(a.out);
    nlohmann::json list = nlohmann::json::array();
    std::map<std::string, std::vector<int64_t>> faces;
    for (int64_t i = 0; i < a.count; ++i)
      for (SynthFamily f : families) {
        const uint64_t seed = first + uint64_t(i);
        Mesh m = synth_mesh(f, seed);
        normalize(m, NormalizeMode::Training);
        const std::string name = fmt::format("{}-{}.obj", synth_family_name(f), seed);
        write_mesh(m, (fs::path(a.out) / name).string());
        list.push_back({{"file", name}, {"family", synth_family_name(f)}, {"seed", seed}, {"faces", m.F.size()}});
        faces[synth_family_name(f)].push_back(int64_t(m.F.size()));
      }
    nlohmann::json doc = {{"format", "treemesh-synth"}, {"version", 1}, {"held_out", a.held_out},
                          {"first_seed", first}, {"count_per_family", a.count}, {"meshes", list}};
    write_file_atomic((fs::path(a.out) / "synth.json").string(), doc.dump(1) + "\n");
    for (auto& [name, v] : faces) {
      std::sort(v.begin(), v.end());
      std::printf("%-11s %4zu meshes, faces min %3lld median %3lld max %3lld\n", name.c_str(), v.size(),
                  (long long)v.front(), (long long)v[v.size() / 2], (long long)v.back());
    }
    std::printf("%zu meshes (seeds %llu..%llu%s) -> %s\n", list.size(), (unsigned long long)first,
                (unsigned long long)(first + uint64_t(a.count) - 1), a.held_out ? ", held out" : "", a.out.c_str());
  }
  if (!a.gallery.empty()) {
    const int size = 200, columns = std::max(1, a.columns);
    std::vector<eval::Image> cells;
    std::vector<eval::GalleryEntry> entries;
    for (SynthFamily f : families)
      for (int c = 0; c < columns; ++c) {
        const uint64_t seed = first + uint64_t(c);
        const Mesh m = synth_mesh(f, seed);
        eval::Image img = eval::render_mesh(m, {.size = size});
        entries.push_back({.name = fmt::format("{} {}", synth_family_name(f), seed), .png = eval::encode_png(img)});
        entries.back().legend = {{"faces", m.F.size()}};
        cells.push_back(std::move(img));
      }
    if (fs::path(a.gallery).extension() == ".png")
      write_file_atomic(a.gallery, eval::encode_png(tile(cells, columns, size)));
    else
      write_file_atomic(a.gallery, eval::make_gallery_page("treemesh dataset synth", entries));
    std::printf("gallery: %zu families x %d seeds (one row per family, in the order of --families) -> %s\n",
                families.size(), columns, a.gallery.c_str());
  }
  return 0;
}

const bool registered = cli::add_command(
    "dataset synth", "procedural low-poly meshes (boxes, prisms, spheres, nuts, stairs, voxels, scenes) and their gallery",
    [](CLI::App& sub) {
      auto a = std::make_shared<SynthArgs>();
      sub.add_option("--families", a->families, "'all' or a comma-separated list of families")->capture_default_str();
      sub.add_option("--out,-o", a->out, "write NAME-SEED.obj files and synth.json here");
      sub.add_option("--count", a->count, "meshes per family (with --out)")
          ->check(CLI::Range(int64_t{1}, int64_t{1000000}));
      sub.add_option("--first-seed", a->first_seed, "first seed (within the chosen range)")->capture_default_str();
      sub.add_flag("--held-out", a->held_out, "draw from the held-out seeds, which training never uses");
      sub.add_option("--gallery", a->gallery, "render every family: FILE.html (captioned) or FILE.png (one row per family)");
      sub.add_option("--columns", a->columns, "gallery seeds per family")
          ->check(CLI::Range(1, 64))
          ->capture_default_str();
      return [a] { return run_synth(*a); };
    });

}  // namespace
}  // namespace treemesh
