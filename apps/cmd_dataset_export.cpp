// `treemesh dataset export DATASET -o DIR [--split eval]`: one mesh file per sample of a
// split, e.g. the held-out minetest meshes as references for `treemesh bench quality`.
#include <cctype>
#include <cstdio>
#include <filesystem>
#include <fstream>

#include "command.hpp"
#include "treemesh/data/dataset.hpp"
#include "treemesh/error.hpp"
#include "treemesh/mesh/io.hpp"

namespace {

struct ExportArgs {
  std::string dir, out, split = "eval", format = "obj";
  int64_t limit = 0, max_faces = 0;
};

// NNNNN_<file stem>: the dataset index keeps names unique and sorted like the manifest.
std::string sample_file_name(const treemesh::DatasetSample& s, const std::string& format) {
  char idx[16];
  std::snprintf(idx, sizeof idx, "%05lld_", (long long)s.index);
  std::string stem = std::filesystem::path(s.path).stem().string();
  for (char& c : stem)
    if (!std::isalnum(static_cast<unsigned char>(c)) && c != '-' && c != '_') c = '_';
  return idx + stem + "." + format;
}

int run_export(const ExportArgs& a) {
  if (a.format != "obj" && a.format != "ply" && a.format != "glb")
    treemesh::fail("--format: expected obj, ply or glb, got '{}'", a.format);
  auto d = treemesh::Dataset::open(a.dir);
  auto items = d.split(a.split);
  if (items.empty()) treemesh::fail("{}: split '{}' has no samples", a.dir, a.split);
  // Written into OUT.partial beside OUT and renamed at the end: a full disk or a kill leaves
  // no half-filled OUT (an existing OUT is replaced only once the new one is complete).
  namespace fs = std::filesystem;
  const fs::path out = fs::path(a.out).lexically_normal();
  std::error_code ec;
  if (fs::exists(out, ec) && !fs::is_empty(out, ec) && !fs::exists(out / "SAMPLES.tsv", ec))
    treemesh::fail("{}: exists and is not an earlier export (no SAMPLES.tsv): choose another folder", a.out);
  fs::path partial = out;
  partial += ".partial";
  // a folder of that name that an export did not make (no marker) is the user's: kept
  const fs::path marker = partial / ".treemesh-staging";
  if (fs::exists(partial, ec) && !fs::exists(marker, ec))
    treemesh::fail("{}: exists and was not made by dataset export: move it away or choose another output",
                   partial.string());
  fs::remove_all(partial);
  fs::create_directories(partial);
  treemesh::write_file_atomic(marker.string(), "an export being written; renamed over the output when done\n");
  std::string listing = "file\tsource\tpackage\tlicense\tfaces\toriginal\n";
  int64_t written = 0;
  for (int64_t i : items) {
    const auto& s = d.sample(i);
    if (a.max_faces > 0 && s.faces > a.max_faces) continue;
    if (a.limit > 0 && written >= a.limit) break;
    const std::string name = sample_file_name(s, a.format);
    try {
      treemesh::write_mesh(d.load_float(i), (partial / name).string());
    } catch (...) {
      fs::remove_all(partial, ec);
      throw;
    }
    listing += name + "\t" + s.source + "\t" + s.package + "\t" + s.license + "\t" + std::to_string(s.faces) + "\t" +
               s.path + "\n";
    ++written;
  }
  try {
    treemesh::write_file_atomic((partial / "SAMPLES.tsv").string(), listing);
  } catch (...) {
    fs::remove_all(partial, ec);
    throw;
  }
  fs::remove(marker, ec);
  fs::remove_all(out);  // empty, or an earlier export
  fs::rename(partial, out);
  std::printf("wrote %lld %s meshes of split '%s' to %s (list and licences: SAMPLES.tsv)\n", (long long)written,
              a.format.c_str(), a.split.c_str(), a.out.c_str());
  return 0;
}

const bool registered = treemesh::cli::add_command(
    "dataset export", "write the meshes of one split as files (e.g. eval references for bench quality)",
    [](CLI::App& sub) {
      auto a = std::make_shared<ExportArgs>();
      sub.add_option("dataset", a->dir, "DATASET folder")->required();
      sub.add_option("-o,--out", a->out, "output folder")->required();
      sub.add_option("--split", a->split, "train, val or eval")->capture_default_str();
      sub.add_option("--format", a->format, "obj, ply or glb")->capture_default_str();
      sub.add_option("--limit", a->limit, "at most N meshes (0: all)")->check(CLI::NonNegativeNumber);
      sub.add_option("--max-faces", a->max_faces, "skip samples with more faces (0: no limit)")->check(CLI::NonNegativeNumber);
      return [a] { return run_export(*a); };
    });

}  // namespace
