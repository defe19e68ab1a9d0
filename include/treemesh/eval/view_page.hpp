#pragma once
// Self-contained HTML pages (no server, no network): `treemesh view` side-by-side meshes with
// a shared orbit camera, and a gallery of rendered thumbnails for a report folder. The
// viewer script (three.js bundled by scripts/build-web.sh) is inlined into each page.
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "treemesh/mesh/mesh.hpp"

namespace treemesh::eval {

struct ViewPanel {
  std::string name;
  bool is_points = false;
  Mesh mesh = {};                      // when !is_points
  std::vector<Vec3> points = {};       // when is_points, #N by 3
  std::vector<int32_t> flipped = {};   // faces drawn red (normal opposite the reference's)
  nlohmann::json legend = nlohmann::json::object();  // label -> number or text
};

// The bundled viewer script: $TREEMESH_VIEWER_JS, else web/dist/treemesh-viewer.js of the
// source tree. Throws Error naming the path and how to build it when missing.
std::string load_viewer_script();

// The page; each panel is normalized (bbox centered, diagonal 1). [O(total V + F)]
std::string make_view_page(const std::string& title, const std::vector<ViewPanel>& panels,
                           const std::string& viewer_script);

struct GalleryEntry {
  std::string name;
  std::string png;    // PNG bytes of the thumbnail
  std::string link = {};  // relative link (e.g. a view page), may be empty
  nlohmann::json legend = nlohmann::json::object();
};
// Thumbnails inlined as data: URLs, captions from the legends. [O(total PNG bytes)]
std::string make_gallery_page(const std::string& title, const std::vector<GalleryEntry>& entries);

// Standard base64 (RFC 4648, with padding). [O(n)]
std::string base64_encode(const std::string& bytes);

}  // namespace treemesh::eval
