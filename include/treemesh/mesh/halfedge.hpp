#pragma once
// The half-edge structure of a quantized mesh (spec 1.9) and the manifold/orientation
// checks that decide whether a mesh can be tokenized.
#include <optional>
#include <string>
#include <vector>

#include "treemesh/mesh/mesh.hpp"

namespace treemesh {

// Face i owns half-edges 3i (a,b), 3i+1 (b,c), 3i+2 (c,a); next() cycles within the face.
struct HalfEdgeMesh {
  std::vector<int32_t> tail, head;  // #H = 3F vertex indices
  std::vector<int32_t> twin;        // #H, -1 on the boundary
  int32_t num_vertices = 0;

  int32_t size() const { return static_cast<int32_t>(tail.size()); }
  static int32_t next(int32_t h) { return h % 3 == 2 ? h - 2 : h + 1; }
  static int32_t face(int32_t h) { return h / 3; }
};

// Why a mesh cannot be tokenized, with the place it happens.
struct ManifoldIssue {
  enum Kind { DuplicateDirectedEdge, NonManifoldVertex, IndexOutOfRange } kind;
  std::string message;  // e.g. "directed edge (12, 40) is used by faces 7 and 31: ..."
};

// Builds half-edges and twins; returns the first issue found, or nullopt. [O(F)]
std::optional<ManifoldIssue> build_halfedges(const QuantMesh& m, HalfEdgeMesh& out);

// Summary of a mesh's topology (for inspect). [O(F)]
struct Topology {
  int64_t components = 0;       // edge-connected face components
  int64_t boundary_loops = 0;
  int64_t boundary_edges = 0;
  bool closed = false;          // no boundary edges
  std::vector<ManifoldIssue> issues;  // the first issue found; empty when tokenizable
  bool tokenizable() const { return issues.empty(); }
};
Topology analyze_topology(const QuantMesh& m);

}  // namespace treemesh
