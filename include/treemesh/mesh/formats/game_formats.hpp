#pragma once
// Readers for the binary mesh formats of three free games shipped by Debian:
//  - 0 A.D. PMD ("PSMD", versions 1-4): one indexed mesh, Y up.
//  - SuperTuxKart SPM ("SP", version 1, static or skinned): buffers per material, Irrlicht
//    axes (Y up, left-handed).
//  - MegaGlest G3D (version 4): several morph meshes, frame 0 is used; Z up.
// All readers return a Z-up, right-handed Mesh with counter-clockwise (outward) faces, and
// are bounds-checked: truncated or hostile bytes end in one treemesh::Error such as
// "FILE offset 812: truncated vertex block (needs 3200 bytes, 17 left)"; never a crash.
// Format details and the axis conventions (checked against stored normals of the Debian
// packages) are in docs/dataset.md. read_mesh (mesh/io.hpp) reaches them through the format
// table (formats/format_table.hpp).
#include <string>
#include <string_view>

#include "treemesh/mesh/mesh.hpp"

namespace treemesh {

// Each parser reads a whole file held in memory; `where` names it in errors. [O(size)]
Mesh parse_pmd(std::string_view bytes, const std::string& where);
Mesh parse_spm(std::string_view bytes, const std::string& where);
Mesh parse_g3d(std::string_view bytes, const std::string& where);

// Writers for tests and fixtures: a mesh (Z up) in the same conventions the readers
// undo, so parse_X(write_X(m)) == m up to float precision. [O(V + F)]
std::string write_pmd(const Mesh& m);
std::string write_spm(const Mesh& m);
std::string write_g3d(const Mesh& m, int frames = 1);

}  // namespace treemesh
