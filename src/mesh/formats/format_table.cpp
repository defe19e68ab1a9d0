// The format table (see format_table.hpp).
#include "treemesh/mesh/formats/format_table.hpp"

#include <algorithm>
#include <filesystem>

#include "treemesh/error.hpp"
#include "treemesh/mesh/formats/game_formats.hpp"

namespace treemesh {
namespace {

using U = UpAxis;

// extension, our mesh reader (nullptr: assimp), up axis as read, surfaces, point reader,
// point-cloud test. assimp's Y-up formats are those whose specification says so (OBJ by
// the convention of the tools that write it).
constexpr MeshFormat kFormats[] = {
    {"pmd", parse_pmd, U::Z, true, nullptr, nullptr},  // 0 A.D.
    {"spm", parse_spm, U::Z, true, nullptr, nullptr},  // SuperTuxKart
    {"g3d", parse_g3d, U::Z, true, nullptr, nullptr},  // MegaGlest
    {"obj", nullptr, U::Y, true, nullptr, nullptr},
    {"ply", nullptr, U::Z, true, parse_ply_points, ply_has_no_faces},
    {"stl", nullptr, U::Z, true, nullptr, nullptr},
    {"off", nullptr, U::Z, true, nullptr, nullptr},
    {"glb", nullptr, U::Y, true, nullptr, nullptr},
    {"gltf", nullptr, U::Y, true, nullptr, nullptr},
    {"fbx", nullptr, U::Y, true, nullptr, nullptr},
    {"dae", nullptr, U::Y, true, nullptr, nullptr},
    {"3ds", nullptr, U::Z, true, nullptr, nullptr},
    {"b3d", nullptr, U::Y, true, nullptr, nullptr},
    {"x", nullptr, U::Y, true, nullptr, nullptr},
    {"xyz", nullptr, U::Z, false, parse_xyz_points, nullptr},
    {"xyzn", nullptr, U::Z, false, parse_xyz_points, nullptr},
    {"xyzrgb", nullptr, U::Z, false, parse_xyz_points, nullptr},
    {"pts", nullptr, U::Z, false, parse_pts_points, nullptr},
    {"npy", nullptr, U::Z, false, parse_npy_points, nullptr},
    {"pcd", nullptr, U::Z, false, parse_pcd_points, nullptr},
};

}  // namespace

std::span<const MeshFormat> mesh_formats() { return kFormats; }

std::string extension_of(const std::string& path) {
  std::string e = std::filesystem::path(path).extension().string();
  if (!e.empty()) e.erase(0, 1);
  std::transform(e.begin(), e.end(), e.begin(), [](unsigned char c) { return char(std::tolower(c)); });
  return e;
}

const MeshFormat* format_of(const std::string& path) {
  const std::string e = extension_of(path);
  for (const MeshFormat& f : kFormats)
    if (f.extension == e) return &f;
  return nullptr;
}

bool is_surface_file(const std::string& path) {
  const MeshFormat* f = format_of(path);
  return f && f->surfaces;
}

std::string extensions_list(bool surfaces_only) {
  std::string out;
  for (const MeshFormat& f : kFormats)
    if (f.surfaces || !surfaces_only) out += (out.empty() ? "." : ", .") + std::string(f.extension);
  return out;
}

}  // namespace treemesh
