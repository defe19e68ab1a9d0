#pragma once
// Headless pictures of a mesh: a small software rasterizer (z-buffer, Lambert shading,
// wireframe overlay, fixed camera) and PNG encoding/decoding through libpng.
#include <cstdint>
#include <string>
#include <vector>

#include "treemesh/mesh/mesh.hpp"

namespace treemesh::eval {

struct Image {
  int width = 0, height = 0;
  std::vector<uint8_t> rgb;  // height x width x 3, row-major, top row first
  std::array<uint8_t, 3> at(int x, int y) const {
    size_t i = 3 * (static_cast<size_t>(y) * width + x);
    return {rgb[i], rgb[i + 1], rgb[i + 2]};
  }
};

struct RenderOptions {
  int size = 800;          // output width and height in pixels
  bool wireframe = true;   // dark edges over the shading
  int supersample = 2;     // rendered at size * supersample, then box-filtered
  // Camera direction (from the target towards the eye; z up). The default looks from the
  // front-right, a little above, like a product shot.
  Vec3 eye_direction{1.0, -1.6, 0.9};
};

inline constexpr std::array<uint8_t, 3> kBackground{255, 255, 255};

// Renders the mesh normalized to its bounding box (orthographic, fitted to the frame).
// Front faces are shaded blue-grey, back faces (seen from behind: flipped or open) orange.
// Throws Error for size outside 16..8192. [O(size^2 + F * face pixels)]
Image render_mesh(const Mesh& m, const RenderOptions& options = {});

// 8-bit RGB PNG bytes. [O(pixels)]
std::string encode_png(const Image& image);
// Decodes any PNG libpng reads to 8-bit RGB. Throws Error "WHERE: not a PNG: REASON".
Image decode_png(const std::string& bytes, const std::string& where = "png");

}  // namespace treemesh::eval
