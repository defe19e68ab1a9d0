#pragma once
// Counts and topology flags of a float mesh as a user sees it: vertices at exactly the same
// position are treated as one vertex (OBJ/GLB files often split them for normals or UVs).
#include <cstdint>

#include "treemesh/mesh/mesh.hpp"

namespace treemesh::eval {

struct MeshStats {
  int64_t faces = 0;
  int64_t vertices = 0;           // distinct positions used by faces
  int64_t components = 0;         // edge-connected face components
  int64_t degenerate_faces = 0;   // zero area
  int64_t boundary_edges = 0;     // undirected edges with exactly one face
  int64_t nonmanifold_edges = 0;  // undirected edges with three or more faces
  int64_t nonmanifold_vertices = 0;  // vertices whose faces form more than one fan
  bool manifold = false;     // no non-manifold edge or vertex
  bool oriented = false;     // manifold and no directed edge used twice (consistent winding)
  bool watertight = false;   // manifold and no boundary edge
  double area = 0.0;
  double bbox_diagonal = 0.0;
};

// Welds identical positions (weld_mesh, sorted), then reads the edge map. [O(V log V + F)]
MeshStats compute_mesh_stats(const Mesh& m);

}  // namespace treemesh::eval
