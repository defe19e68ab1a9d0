#pragma once
// The one table of input file formats, by extension: which reader reads a file, the up axis
// of what it returns, and whether it can be a point cloud. read_mesh (mesh/io.hpp), the
// dataset build (which files it collects, which it turns Z up) and point-cloud detection
// (point_cloud.hpp) all look formats up here. Adding an input format is one reader file
// in src/mesh/formats/ and one row of kFormats in format_table.cpp.
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "treemesh/mesh/formats/point_cloud.hpp"
#include "treemesh/mesh/mesh.hpp"
#include "treemesh/mesh/up_axis.hpp"

namespace treemesh {

struct MeshFormat {
  std::string_view extension;  // lower case, without the dot
  // Our reader of the whole file in memory, returning a Z-up, right-handed mesh; nullptr:
  // assimp reads the file and keeps its axes.
  Mesh (*read_mesh)(std::string_view bytes, const std::string& where);
  // Up axis of the mesh as read: Z for our readers; for assimp formats the format's
  // convention, which the dataset build turns Z up (`dataset build --up auto`).
  UpAxis up;
  // The format stores surfaces: the dataset build collects its files from folders.
  bool surfaces;
  // Points without faces: their reader (nullptr: never a point cloud), and whether a given
  // file is one (nullptr: every file of the format is).
  std::vector<Point3f> (*read_points)(std::string_view bytes, const std::string& where);
  bool (*is_point_cloud)(std::string_view bytes, const std::string& where);
};


// Every known format, one row each. [O(1)]
std::span<const MeshFormat> mesh_formats();

// The row for `path`'s extension (case-insensitive; a dot in a folder name is not an
// extension), or nullptr for an unknown one. [O(formats)]
const MeshFormat* format_of(const std::string& path);

// Whether `path`'s format stores surfaces (what commands collect from folders: dataset
// build, eval --pairs, view --gallery). By extension only. [O(formats)]
bool is_surface_file(const std::string& path);

// The extensions of the table, or of its surface formats only, ".pmd, .spm, ..." (for
// messages). [O(formats)]
std::string extensions_list(bool surfaces_only = false);

// The lower-case extension of `path` without the dot, "" if it has none. [O(length)]
std::string extension_of(const std::string& path);

}  // namespace treemesh
