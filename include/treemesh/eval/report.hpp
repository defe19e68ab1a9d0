#pragma once
// Tables of evaluated pairs: per-pair rows and a summary (mean, median) as JSON and Markdown.
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "treemesh/eval/metrics.hpp"

namespace treemesh::eval {

struct EvalRow {
  std::string name;        // pair label (file stem or given name)
  std::string method;      // "treemesh", "decimate", ... or empty
  std::string pred_path, ref_path;
  PairMetrics metrics;
  // The same pair measured under other normalizations (report.json lists their CD and NC).
  std::vector<PairMetrics> other_frames = {};
};

nlohmann::json to_json(const MeshStats& s);
nlohmann::json to_json(const PairMetrics& m);
// {"pairs": [...], "summary": {metric: {"mean", "median"}}, per method when methods are set}.
// [O(rows log rows)]
nlohmann::json rows_to_json(const std::vector<EvalRow>& rows);
// A Markdown table (one line per row) followed by mean and median lines per method.
std::string rows_to_markdown(const std::vector<EvalRow>& rows);

}  // namespace treemesh::eval
