#pragma once
// Panels for a view page comparing meshes with a reference: each gets its metrics in the
// legend and its faces flipped relative to the reference marked.
#include <optional>
#include <string>
#include <vector>

#include "treemesh/eval/metrics.hpp"
#include "treemesh/eval/view_page.hpp"

namespace treemesh::eval {

struct NamedMesh {
  std::string name;
  Mesh mesh;
  std::string path = {};  // the file it came from, if any (reports record it)
};

// points: optional input cloud shown first; ref: optional reference shown next (without it
// only counts are shown). [O(evaluate_pair) per mesh]
std::vector<ViewPanel> comparison_panels(const std::vector<NamedMesh>& meshes, const std::optional<NamedMesh>& ref,
                                         const std::vector<Vec3>& points, const EvalOptions& options);

}  // namespace treemesh::eval
