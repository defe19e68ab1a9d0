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
#include "treemesh/util/file_io.hpp"
#include "treemesh/util/staging_folder.hpp"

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
  // Written into OUT.partial beside OUT and renamed at the end (StagingFolder): a full disk
  // or a kill leaves no half-filled OUT (an existing OUT is replaced only once the new one is
  // complete).
  namespace fs = std::filesystem;
  const treemesh::StagingFolder st = treemesh::staging_folder_for(a.out);
  std::error_code ec;
  if (fs::exists(st.out, ec) && !fs::is_empty(st.out, ec) && !fs::exists(st.out / "SAMPLES.tsv", ec))
    treemesh::fail("{}: exists and is not an earlier export (no SAMPLES.tsv): choose another folder", a.out);
  treemesh::begin_staging_folder(st, "dataset export", false);
  std::string listing = "file\tsource\tpackage\tlicense\tfaces\toriginal\n";
  int64_t written = 0;
  try {
    for (int64_t i : items) {
      const auto& s = d.sample(i);
      if (a.max_faces > 0 && s.faces > a.max_faces) continue;
      if (a.limit > 0 && written >= a.limit) break;
      const std::string name = sample_file_name(s, a.format);
      treemesh::write_mesh(d.load_float(i), (st.partial / name).string());
      listing += name + "\t" + s.source + "\t" + s.package + "\t" + s.license + "\t" + std::to_string(s.faces) +
                 "\t" + s.path + "\n";
      ++written;
    }
    treemesh::write_file_atomic((st.partial / "SAMPLES.tsv").string(), listing);
  } catch (...) {
    treemesh::drop_staging_folder(st);
    throw;
  }
  treemesh::finish_staging_folder(st);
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
