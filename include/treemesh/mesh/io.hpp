#pragma once
// Reading meshes (everything assimp reads, plus the formats of mesh/formats/) and writing
// OBJ, PLY and GLB. Writers are atomic: they write PATH.tmp-XXXX and rename it over PATH.
#include <span>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "treemesh/mesh/mesh.hpp"
#include "treemesh/util/file_io.hpp"  // read_file, write_file_atomic

namespace treemesh {

// Reads every mesh of the scene in `path`, applies node transforms, triangulates polygons,
// and merges them into one Mesh; vertices with exactly the same position are welded (grid
// welding is clean_and_sort's). Formats with a reader of our own in the format table
// (mesh/formats/format_table.hpp: .pmd, .spm, .g3d) go to it and come back Z up; assimp
// formats keep their file's axes, as the reference does.
// Throws Error: "PATH: cannot read: REASON", "PATH: no triangles", "PATH: vertex 12 is NaN".
// [O(file size)]
Mesh read_mesh(const std::string& path);

// Key / value pairs a writer records with the mesh (provenance: the model, its hash, the
// seed, the settings): OBJ "# key: value" lines, PLY "comment key: value" lines, GLB
// asset.extras. Newlines in keys and values become spaces.
using MeshMetadata = std::vector<std::pair<std::string, std::string>>;

// Writes by extension: .obj, .ply (binary little endian), .glb. [O(V + F)]
void write_mesh(const Mesh& m, const std::string& path, const MeshMetadata& meta = {});

// The extensions write_mesh knows, lower case without the dot: obj, ply, glb. [O(1)]
std::span<const std::string_view> mesh_output_extensions();

// "" when write_mesh knows `path`'s extension, else the message saying so (it lists the
// known ones). [O(1)]
std::string mesh_output_format_problem(const std::string& path);

// Throws Error when write_mesh could not write `path`: an unknown extension (the message
// lists the known ones) or a folder that does not exist. For checking outputs before
// long work. [O(1)]
void check_mesh_output_path(const std::string& path);


}  // namespace treemesh
