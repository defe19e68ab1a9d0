#pragma once
// Mesh completion (the reference author's completion fork): a partial mesh is tokenized as a
// training mesh would be, its targets are forced through the decoder, and generation goes on
// from the tree state they leave (the last component's stack, the components so far). This
// header is the model-free part: the forced prefix, and joining the generated faces back
// onto the partial mesh as the user gave it, with a report of the seam.
#include <cstdint>
#include <functional>
#include <vector>

#include "treemesh/mesh/mesh.hpp"
#include "treemesh/token/tree_sequence.hpp"

namespace treemesh {

struct ForcedPrefix {
  QuantMesh mesh;            // the partial on the model's grid, cleaned and sorted
  DecoderSequence sequence;  // its training sequence without the final EOS (the forced steps)
  // mesh.V[i] stands for input vertex input_vertex[i] of the partial as given (the first of
  // the input vertices that quantize to that grid cell)
  std::vector<int32_t> input_vertex;
  int64_t faces() const { return int64_t(mesh.F.size()); }
};

// partial: the partial mesh already in the model's normalized frame ([-0.5, 0.5]; vertices
// outside are clipped), with the same vertex order as the mesh the user gave. Quantizes it to
// `bits`, cleans it and tokenizes it. Throws Error "partial mesh: ..." when nothing is left,
// when it has more than max_faces faces (0: no limit) or cannot be tokenized (non-manifold,
// inconsistent winding at 7 bits, ...). [O(V log V + F log F)]
ForcedPrefix completion_prefix(const Mesh& partial, int bits, int64_t max_faces = 0);

// What happened along the partial mesh's open edges (one face) once the new faces are added.
struct SeamReport {
  int64_t open_edges = 0;    // the partial's boundary edges
  int64_t joined = 0;        // now shared with exactly one new face of opposite winding
  int64_t still_open = 0;    // no new face on them
  int64_t misoriented = 0;   // one new face on them, with the same winding (a flipped seam)
  int64_t non_manifold = 0;  // edges of the whole result with three or more faces
  bool manifold() const { return misoriented == 0 && non_manifold == 0; }
};

// The seam of `joined`, whose first `partial_faces` faces are the partial's. [O(V + F)]
SeamReport seam_report(const Mesh& joined, size_t partial_faces);

struct JoinedMesh {
  Mesh mesh;              // the partial's vertices and faces exactly as given, then the new ones
  int64_t kept_faces = 0, new_faces = 0;
  int64_t dropped_faces = 0;  // generated faces left out: degenerate, repeated, or refused by keep_face
  SeamReport seam;
};

// Joins generation's output onto the partial as given. generated.V starts with the prefix's
// grid vertices (ids below prefix.mesh.V.size() are partial vertices) and generated.F with the
// prefix's faces (the first prefix.faces() of them). A new face that uses a partial grid vertex
// uses the partial's own vertex; new vertices go through to_input (grid position in the
// model's frame -> the partial's frame). keep_face (optional) sees each new face in the model
// frame (three dequantized corners) and may refuse it (region remeshing keeps only faces of the
// region). Degenerate faces and faces with the corner set of an earlier face are dropped.
// [O(V + F)]
JoinedMesh join_completion(const Mesh& partial, const ForcedPrefix& prefix, const QuantMesh& generated,
                           const std::function<Vec3(const Vec3&)>& to_input,
                           const std::function<bool(const std::array<Vec3, 3>&)>& keep_face = {});

}  // namespace treemesh
