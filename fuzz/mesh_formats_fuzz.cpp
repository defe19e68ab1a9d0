// Fuzz target: an arbitrary byte string through every reader of the format table (PMD, SPM,
// G3D meshes; PLY and XYZ point clouds); each checks its own magic, so one input reaches the
// reader it was mutated from. Built as ckpt_open_fuzz.cpp says.
#include <cstdint>
#include <string_view>

#include "treemesh/error.hpp"
#include "treemesh/mesh/formats/format_table.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string_view bytes(reinterpret_cast<const char*>(data), size);
  for (const treemesh::MeshFormat& f : treemesh::mesh_formats()) {
    try {
      if (f.read_mesh) {
        const treemesh::Mesh m = f.read_mesh(bytes, "fuzz");
        for (const treemesh::Face& face : m.F)
          for (int32_t c : face)
            if (c < 0 || static_cast<size_t>(c) >= m.V.size()) __builtin_trap();  // a reader bug
      }
      if (f.is_point_cloud) f.is_point_cloud(bytes, "fuzz");
      if (f.read_points) f.read_points(bytes, "fuzz");
    } catch (const treemesh::Error&) {
    }
  }
  return 0;
}
