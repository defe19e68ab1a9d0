#include "treemesh/eval/report.hpp"

#include <algorithm>
#include <map>

#include <fmt/format.h>

namespace treemesh::eval {

namespace {
struct Column {
  const char* key;
  double (*get)(const PairMetrics&);
};
const Column kColumns[] = {
    {"chamfer", [](const PairMetrics& m) { return m.chamfer; }},
    {"chamfer_surface", [](const PairMetrics& m) { return m.chamfer_surface; }},
    {"nc", [](const PairMetrics& m) { return m.nc; }},
    {"abs_nc", [](const PairMetrics& m) { return m.abs_nc; }},
    {"flipped_fraction", [](const PairMetrics& m) { return m.flipped_fraction; }},
    {"pred_faces", [](const PairMetrics& m) { return double(m.pred.faces); }},
    {"ref_faces", [](const PairMetrics& m) { return double(m.ref.faces); }},
    // the output's faces over the reference's (the synthetic gate: median within 25% of 1)
    {"faces_ratio", [](const PairMetrics& m) { return m.ref.faces ? double(m.pred.faces) / double(m.ref.faces) : 0.0; }},
    // 1 for a closed (watertight) manifold output: the mean is the share of closed outputs
    {"closed", [](const PairMetrics& m) { return m.pred.watertight && m.pred.manifold ? 1.0 : 0.0; }},
};

double mean_of(std::vector<double> v) {
  double s = 0;
  for (double x : v) s += x;
  return v.empty() ? 0.0 : s / double(v.size());
}
double median_of(std::vector<double> v) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  size_t n = v.size();
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

// Rows grouped by method, in first-seen order.
std::vector<std::pair<std::string, std::vector<const EvalRow*>>> by_method(const std::vector<EvalRow>& rows) {
  std::vector<std::pair<std::string, std::vector<const EvalRow*>>> groups;
  for (const EvalRow& r : rows) {
    auto it = std::find_if(groups.begin(), groups.end(), [&](auto& g) { return g.first == r.method; });
    if (it == groups.end()) {
      groups.push_back({r.method, {}});
      it = groups.end() - 1;
    }
    it->second.push_back(&r);
  }
  return groups;
}

nlohmann::json summary(const std::vector<const EvalRow*>& rows) {
  nlohmann::json s;
  s["count"] = rows.size();
  for (const Column& c : kColumns) {
    std::vector<double> v;
    for (auto* r : rows) v.push_back(c.get(r->metrics));
    s[c.key] = {{"mean", mean_of(v)}, {"median", median_of(v)}};
  }
  return s;
}

std::string yes_no(bool b) { return b ? "yes" : "no"; }
}  // namespace

nlohmann::json to_json(const MeshStats& s) {
  return {{"faces", s.faces}, {"vertices", s.vertices}, {"components", s.components},
          {"degenerate_faces", s.degenerate_faces}, {"boundary_edges", s.boundary_edges},
          {"nonmanifold_edges", s.nonmanifold_edges}, {"nonmanifold_vertices", s.nonmanifold_vertices},
          {"manifold", s.manifold}, {"oriented", s.oriented}, {"watertight", s.watertight},
          {"area", s.area}, {"bbox_diagonal", s.bbox_diagonal}};
}

nlohmann::json to_json(const PairMetrics& m) {
  return {{"chamfer", m.chamfer}, {"chamfer_pred_to_ref", m.chamfer_pred_to_ref},
          {"chamfer_ref_to_pred", m.chamfer_ref_to_pred}, {"chamfer_surface", m.chamfer_surface},
          {"nc", m.nc}, {"abs_nc", m.abs_nc}, {"nc_pred_to_ref", m.nc_pred_to_ref},
          {"nc_ref_to_pred", m.nc_ref_to_pred}, {"abs_nc_pred_to_ref", m.abs_nc_pred_to_ref},
          {"abs_nc_ref_to_pred", m.abs_nc_ref_to_pred}, {"flipped_fraction", m.flipped_fraction},
          {"points_per_mesh", m.points}, {"normalization", to_string(m.normalization)},
          {"chamfer_definition", "mean Euclidean (not squared) nearest-sample distance, mean of both directions"},
          {"pred", to_json(m.pred)}, {"ref", to_json(m.ref)}};
}

nlohmann::json rows_to_json(const std::vector<EvalRow>& rows) {
  nlohmann::json j;
  j["pairs"] = nlohmann::json::array();
  for (const EvalRow& r : rows) {
    nlohmann::json p = to_json(r.metrics);
    p["name"] = r.name;
    if (!r.method.empty()) p["method"] = r.method;
    p["pred_path"] = r.pred_path;
    p["ref_path"] = r.ref_path;
    for (const PairMetrics& o : r.other_frames)
      p["other_normalizations"][to_string(o.normalization)] = {
          {"chamfer", o.chamfer}, {"chamfer_surface", o.chamfer_surface}, {"nc", o.nc}, {"abs_nc", o.abs_nc},
          {"flipped_fraction", o.flipped_fraction}};
    j["pairs"].push_back(std::move(p));
  }
  auto groups = by_method(rows);
  if (groups.size() == 1 && groups[0].first.empty()) {
    j["summary"] = summary(groups[0].second);
  } else {
    for (auto& [method, members] : groups) j["summary"][method.empty() ? "-" : method] = summary(members);
  }
  return j;
}

std::string rows_to_markdown(const std::vector<EvalRow>& rows) {
  std::string md =
      "| pair | method | CD | CD surf | NC | \\|NC\\| | flipped | faces | verts | comps | manifold | watertight |\n"
      "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---|---|\n";
  for (const EvalRow& r : rows) {
    const PairMetrics& m = r.metrics;
    md += fmt::format("| {} | {} | {:.5f} | {:.5f} | {:.4f} | {:.4f} | {:.3f} | {} | {} | {} | {} | {} |\n", r.name,
                      r.method.empty() ? "-" : r.method, m.chamfer, m.chamfer_surface, m.nc, m.abs_nc,
                      m.flipped_fraction, m.pred.faces, m.pred.vertices, m.pred.components,
                      yes_no(m.pred.manifold), yes_no(m.pred.watertight));
  }
  md += "\n| summary | method | CD | CD surf | NC | \\|NC\\| | flipped | faces | faces / ref | closed |\n"
        "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|\n";
  for (auto& [method, members] : by_method(rows)) {
    nlohmann::json s = summary(members);
    for (const char* stat : {"mean", "median"})
      md += fmt::format("| {} ({}) | {} | {:.5f} | {:.5f} | {:.4f} | {:.4f} | {:.3f} | {:.0f} | {:.2f} | {:.0f}% |\n", stat,
                        members.size(), method.empty() ? "-" : method, s["chamfer"][stat].get<double>(),
                        s["chamfer_surface"][stat].get<double>(), s["nc"][stat].get<double>(),
                        s["abs_nc"][stat].get<double>(), s["flipped_fraction"][stat].get<double>(),
                        s["pred_faces"][stat].get<double>(), s["faces_ratio"][stat].get<double>(),
                        100 * s["closed"]["mean"].get<double>());
  }
  if (!rows.empty())
    md += fmt::format("\nCD: mean Euclidean nearest-sample distance (not squared), {} points per mesh, "
                      "both directions averaged; CD surf: samples to the exact other surface; "
                      "faces / ref: the output's faces over the reference's; closed: the share of outputs that "
                      "are watertight and manifold (in both rows); normalization: {} (bbox centered, diagonal 1).\n",
                      rows[0].metrics.points, to_string(rows[0].metrics.normalization));
  return md;
}

}  // namespace treemesh::eval
