// Phase 1 of dataset build: input discovery and the per-file pipeline (see build.hpp).
#include "build_map.hpp"

#include <sys/stat.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <mutex>
#include <set>
#include <sstream>
#include <unordered_map>

#include "treemesh/util/json_limits.hpp"
#include "treemesh/data/debian_copyright.hpp"
#include "treemesh/data/family.hpp"
#include "treemesh/data/fetch.hpp"
#include "treemesh/data/repair.hpp"
#include "treemesh/data/silhouette.hpp"
#include "treemesh/error.hpp"
#include "treemesh/mesh/formats/format_table.hpp"
#include "treemesh/mesh/halfedge.hpp"
#include "treemesh/mesh/io.hpp"
#include "treemesh/mesh/orient.hpp"
#include "treemesh/mesh/quantize.hpp"
#include "treemesh/token/tree_sequence.hpp"

namespace fs = std::filesystem;

namespace treemesh::detail {
namespace {

// What a fetched package folder says about itself (fetch.hpp), cached per folder.
struct PackageInfo {
  bool found = false;
  std::string root, package, version, source, license;
  bool eval = false;
  DebianCopyright copyright;
};

std::mutex g_pkg_mu;
std::unordered_map<std::string, std::shared_ptr<PackageInfo>> g_pkg_cache;

std::shared_ptr<PackageInfo> package_of(const fs::path& file) {
  std::vector<std::string> visited;
  std::shared_ptr<PackageInfo> found;
  for (fs::path d = file.parent_path(); !d.empty(); d = d.parent_path()) {
    const std::string ds = d.string();
    {
      std::lock_guard<std::mutex> lock(g_pkg_mu);
      if (auto it = g_pkg_cache.find(ds); it != g_pkg_cache.end()) {
        found = it->second;
        break;
      }
    }
    visited.push_back(ds);
    if (fs::exists(d / kPackageMarker)) {
      auto info = std::make_shared<PackageInfo>();
      try {
        auto j = parse_untrusted_json(read_file((d / kPackageMarker).string()), (d / kPackageMarker).string());
        info->found = true;
        info->root = ds;
        info->package = j.value("package", "");
        info->version = j.value("version", "");
        info->source = j.value("source", "");
        info->license = j.value("license", "");
        info->eval = j.value("eval", false);
        std::string c = j.value("copyright", "");
        if (!c.empty() && fs::exists(d / c)) info->copyright = DebianCopyright::parse(read_file((d / c).string()));
      } catch (const std::exception&) {
        info->found = false;
      }
      found = info;
      break;
    }
    if (d == d.root_path()) break;
  }
  if (!found) found = std::make_shared<PackageInfo>();
  std::lock_guard<std::mutex> lock(g_pkg_mu);
  for (auto& v : visited) g_pkg_cache[v] = found;
  return found;
}

MapResult reject(MapResult r, const std::string& reason, const std::string& detail) {
  r.reason = reason;
  r.detail = detail;
  return r;
}

}  // namespace

uint64_t fnv1a(const void* data, size_t n, uint64_t h) {
  auto p = static_cast<const unsigned char*>(data);
  for (size_t i = 0; i < n; ++i) h = (h ^ p[i]) * 1099511628211ull;
  return h;
}

uint64_t geometry_hash(const QuantMesh& q) {
  // Vertices are sorted by clean_and_sort; a face's starting corner depends on the file, so
  // each face is rotated to start at its smallest index and the faces sorted.
  std::vector<Face> faces = q.F;
  for (Face& f : faces) {
    int k = int(std::min_element(f.begin(), f.end()) - f.begin());
    std::rotate(f.begin(), f.begin() + k, f.end());
  }
  std::sort(faces.begin(), faces.end());
  uint64_t h = fnv1a(&q.bits, sizeof q.bits);
  h = fnv1a(q.V.data(), q.V.size() * sizeof(IVec3), h);
  return fnv1a(faces.data(), faces.size() * sizeof(Face), h);
}

std::vector<InputFile> collect_inputs(const std::vector<std::string>& inputs) {
  std::vector<InputFile> out;
  std::set<std::string> targets;
  for (const auto& in : inputs) {
    fs::path root = fs::path(in).lexically_normal();
    if (root.filename().empty()) root = root.parent_path();
    if (!fs::exists(root)) fail("{}: no such file or folder", in);
    const std::string root_name = root.filename().string();
    std::vector<fs::path> files;
    if (fs::is_regular_file(root)) {
      files.push_back(root);
    } else {
      for (auto it = fs::recursive_directory_iterator(root, fs::directory_options::skip_permission_denied);
           it != fs::recursive_directory_iterator(); ++it) {
        std::error_code ec;
        if (it->is_regular_file(ec) && is_surface_file(it->path().string()))
          files.push_back(it->path());
      }
    }
    for (auto& p : files) {
      InputFile f;
      f.path = p.string();
      f.key = fs::is_regular_file(root) ? root_name : root_name + "/" + p.lexically_relative(root).generic_string();
      struct stat st;
      if (stat(f.path.c_str(), &st) == 0) {
        f.size = st.st_size;
        f.mtime = st.st_mtime;
      }
      out.push_back(f);
    }
  }
  std::sort(out.begin(), out.end(), [](auto& a, auto& b) { return a.key < b.key; });
  // a symlink and its target (MegaGlest shares models between tilesets): keep the first key
  std::vector<InputFile> unique;
  for (auto& f : out) {
    std::error_code ec;
    std::string t = fs::weakly_canonical(f.path, ec).string();
    if (ec) t = f.path;
    if (targets.insert(t).second) unique.push_back(f);
  }
  return unique;
}

MapResult map_file(const InputFile& f, const BuildOptions& opt) {
  MapResult r;
  auto pkg = package_of(fs::path(f.path));
  const std::string root_name = f.key.substr(0, f.key.find('/'));
  std::string rel = f.key.substr(f.key.find('/') + 1);
  if (pkg->found) rel = fs::path(f.path).lexically_relative(pkg->root).generic_string();
  const std::string package = pkg->found ? pkg->package : root_name;
  const std::string source = pkg->found && !pkg->source.empty() ? pkg->source : root_name;
  const bool eval = pkg->eval || std::count(opt.eval_sources.begin(), opt.eval_sources.end(), source) > 0;
  std::string license = pkg->found ? pkg->license : "unknown";
  std::string copyright;
  if (pkg->found)
    if (const CopyrightStanza* st = pkg->copyright.find(rel)) {
      if (!st->license.empty()) license = st->license;
      copyright = st->copyright;
    }
  const Family fam = family_of(package, rel);
  r.meta = {{"path", f.key},
            {"package", package},
            {"version", pkg->found ? pkg->version : ""},
            {"source", source},
            {"eval", eval},
            {"license", license.empty() ? "unknown" : license},
            {"copyright", copyright},
            {"family", fam.key},
            {"one_per_family", fam.one_per_family},
            {"preference", fam.preference}};

  Mesh m;
  try {
    m = read_mesh(f.path);
    // --up names the axes of assimp-read files; our readers return Z up already.
    const MeshFormat* fmt = format_of(f.path);
    if (!fmt || !fmt->read_mesh) {
      const bool y_up = opt.up == "y" || (opt.up == "auto" && fmt && fmt->up == UpAxis::Y);
      turn_z_up(m, y_up ? UpAxis::Y : UpAxis::Z);
    }
    validate(m);
  } catch (const Error& e) {
    return reject(std::move(r), "unreadable", e.what());
  }
  normalize(m, NormalizeMode::Training);
  QuantMesh q;
  try {
    q = quantize_and_clean(m, opt.bits);
  } catch (const Error& e) {
    return reject(std::move(r), "unreadable", e.what());
  }
  r.meta["faces"] = q.F.size();
  r.meta["vertices"] = q.V.size();
  if (q.F.empty()) return reject(std::move(r), "empty after cleaning", "");
  if (int64_t(q.F.size()) < opt.min_faces)
    return reject(std::move(r), "too few faces", fmt::format("{} faces", q.F.size()));
  if (int64_t(q.F.size()) > opt.max_faces)
    return reject(std::move(r), "too many faces", fmt::format("{} faces", q.F.size()));
  Topology topo = analyze_topology(q);
  if (!topo.tokenizable()) {
    // double-sided cards: drop the back copies, then look again
    QuantMesh fixed = q;
    if (const int64_t removed = remove_backface_copies(fixed); removed > 0) {
      q = clean_and_sort(fixed);
      topo = analyze_topology(q);
      r.meta["removed_backfaces"] = removed;
      r.meta["faces"] = q.F.size();
      r.meta["vertices"] = q.V.size();
      if (int64_t(q.F.size()) < opt.min_faces)
        return reject(std::move(r), "too few faces", fmt::format("{} faces without back copies", q.F.size()));
    }
  }
  if (!topo.tokenizable() && topo.issues.front().kind == ManifoldIssue::DuplicateDirectedEdge) {
    // maybe only some faces are wound the other way: re-orient and look again
    QuantMesh fixed = q;
    const int64_t flipped = fix_winding(fixed, WindingPolicy::MajorityOrRefuse);
    if (flipped > 0) {
      fixed = clean_and_sort(fixed);
      Topology t2 = analyze_topology(fixed);
      if (t2.tokenizable() || t2.issues.front().kind != ManifoldIssue::DuplicateDirectedEdge) {
        q = std::move(fixed);
        topo = std::move(t2);
        r.meta["reoriented_faces"] = flipped;
      }
    }
  }
  if (!topo.tokenizable() && opt.drop_nonmanifold > 0) {
    QuantMesh fixed = q;
    int64_t dropped = 0;
    for (int round = 0; round < 3 && !analyze_topology(fixed).tokenizable(); ++round) {
      const int64_t n = drop_nonmanifold_faces(fixed);
      if (n == 0) break;
      dropped += n;
      fixed = clean_and_sort(fixed);
      QuantMesh oriented = fixed;
      if (fix_winding(oriented, WindingPolicy::MajorityOrRefuse) > 0) fixed = clean_and_sort(oriented);
    }
    Topology t2 = analyze_topology(fixed);
    if (t2.tokenizable() && double(dropped) <= opt.drop_nonmanifold * double(q.F.size()) &&
        int64_t(fixed.F.size()) >= opt.min_faces) {
      q = std::move(fixed);
      topo = std::move(t2);
      r.meta["dropped_nonmanifold_faces"] = dropped;
      r.meta["faces"] = q.F.size();
      r.meta["vertices"] = q.V.size();
    }
  }
  if (!topo.tokenizable()) {
    const ManifoldIssue& issue = topo.issues.front();
    // A directed edge used twice is a flipped neighbour unless the edge has > 2 faces.
    std::string reason = "non-manifold";
    if (issue.kind == ManifoldIssue::DuplicateDirectedEdge) {
      std::map<std::pair<int32_t, int32_t>, int> uses;
      for (auto& fc : q.F)
        for (int k = 0; k < 3; ++k) {
          int32_t a = fc[k], b = fc[(k + 1) % 3];
          ++uses[{std::min(a, b), std::max(a, b)}];
        }
      bool over = false;
      for (auto& [e, n] : uses) over |= n > 2;
      reason = over ? "non-manifold" : "inconsistent winding";
    }
    return reject(std::move(r), reason, issue.message);
  }
  int64_t components = 0;
  try {
    Traversal t = encode_traversal(q);
    components = int64_t(t.components.size());
  } catch (const Error& e) {
    return reject(std::move(r), "not tokenizable", e.what());
  }
  r.meta["components"] = components;
  r.meta["sequence_length"] = 2 * int64_t(q.F.size()) + 4 * components + 1;
  if (opt.projection_filter && !eval) {
    Silhouettes s = render_silhouettes(q, opt.view_resolution, opt.min_cluster_fraction);
    for (int v = 0; v < 3; ++v) {
      static const char* names[] = {"top (z)", "front (y)", "side (x)"};
      if (s.area[v] < opt.min_view_area)
        return reject(std::move(r), "projection: tiny view",
                      fmt::format("{} view fills {:.4f} of its image", names[v], s.area[v]));
      if (s.clusters[v] > opt.max_clusters)
        return reject(std::move(r), "projection: several clusters",
                      fmt::format("{} view has {} clusters", names[v], s.clusters[v]));
    }
  }
  r.meta["hash"] = fmt::format("{:016x}", geometry_hash(q));
  r.meshes.quant = std::move(q);
  r.meshes.fine = fine_mesh(m, r.meshes.quant);
  return r;
}

}  // namespace treemesh::detail
