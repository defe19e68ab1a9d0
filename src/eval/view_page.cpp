#include "treemesh/eval/view_page.hpp"

#include <cmath>
#include <cstdlib>
#include <fstream>
#include <sstream>

#include "treemesh/error.hpp"
#include "treemesh/util/install_paths.hpp"
#include "treemesh/eval/metrics.hpp"


namespace treemesh::eval {

namespace {
// HTML-escapes text for element content and attributes. [O(n)]
std::string escape_html(const std::string& s) {
  std::string out;
  for (char c : s) {
    switch (c) {
      case '&': out += "&amp;"; break;
      case '<': out += "&lt;"; break;
      case '>': out += "&gt;"; break;
      case '"': out += "&quot;"; break;
      default: out += c;
    }
  }
  return out;
}

// Text placed inside <script>: "</" would end the element early; "<\/" means the same in JS
// strings and JSON strings.
std::string escape_script(const std::string& s) {
  std::string out;
  out.reserve(s.size());
  for (size_t i = 0; i < s.size(); ++i) {
    if (s[i] == '<' && i + 1 < s.size() && s[i + 1] == '/') {
      out += "<\\/";
      ++i;
    } else {
      out += s[i];
    }
  }
  return out;
}

double round5(double v) { return std::round(v * 1e5) / 1e5; }

nlohmann::json panel_json(const ViewPanel& p) {
  nlohmann::json j;
  j["name"] = p.name;
  j["legend"] = p.legend;
  if (p.is_points) {
    j["kind"] = "points";
    std::vector<Vec3> pts = p.points;
    Mesh as_mesh;  // only V is used: apply_frame moves vertices
    as_mesh.V = pts;
    BoxFrame fr;
    if (!pts.empty()) {
      Vec3 lo = pts[0], hi = pts[0];
      for (auto& q : pts)
        for (int k = 0; k < 3; ++k) lo[k] = std::min(lo[k], q[k]), hi[k] = std::max(hi[k], q[k]);
      for (int k = 0; k < 3; ++k) fr.center[k] = 0.5 * (lo[k] + hi[k]);
      fr.diagonal = std::sqrt((hi[0] - lo[0]) * (hi[0] - lo[0]) + (hi[1] - lo[1]) * (hi[1] - lo[1]) +
                              (hi[2] - lo[2]) * (hi[2] - lo[2]));
    }
    if (fr.diagonal > 0) apply_frame(as_mesh, fr);
    std::vector<double> flat;
    flat.reserve(3 * pts.size());
    for (auto& q : as_mesh.V)
      for (double c : q) flat.push_back(round5(c));
    j["points"] = std::move(flat);
    return j;
  }
  j["kind"] = "mesh";
  Mesh m = p.mesh;
  apply_frame(m, box_frame(m));
  std::vector<double> pos;
  pos.reserve(3 * m.V.size());
  for (auto& v : m.V)
    for (double c : v) pos.push_back(round5(c));
  std::vector<int32_t> faces;
  faces.reserve(3 * m.F.size());
  for (auto& f : m.F)
    for (int32_t v : f) faces.push_back(v);
  j["positions"] = std::move(pos);
  j["faces"] = std::move(faces);
  j["flipped"] = p.flipped;
  return j;
}

const char* kStyle = R"(
body{font-family:system-ui,sans-serif;margin:0;background:#fff;color:#222}
header{padding:8px 14px;display:flex;gap:18px;align-items:center;border-bottom:1px solid #ddd}
h1{font-size:17px;margin:0}
#panels{display:grid;grid-template-columns:repeat(auto-fit,minmax(340px,1fr));gap:8px;padding:8px}
.panel{position:relative;border:1px solid #ddd;border-radius:6px;overflow:hidden}
.panel canvas{width:100%;height:420px;display:block}
.legend{position:absolute;left:8px;top:6px;font-size:12px;background:rgba(255,255,255,.85);padding:4px 6px;border-radius:4px}
.legend .name{font-weight:600;margin-bottom:2px}
.legend td{padding:0 6px 0 0}
.key span{display:inline-block;width:11px;height:11px;margin:0 4px 0 10px;vertical-align:middle}
#render-report{display:none}
.gallery{display:grid;grid-template-columns:repeat(auto-fill,minmax(220px,1fr));gap:10px;padding:10px}
.gallery figure{margin:0;border:1px solid #ddd;border-radius:6px;padding:6px}
.gallery img{width:100%}
.gallery figcaption{font-size:12px}
)";
}  // namespace

std::string base64_encode(const std::string& bytes) {
  static const char* table = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  std::string out;
  out.reserve((bytes.size() + 2) / 3 * 4);
  size_t i = 0;
  for (; i + 2 < bytes.size(); i += 3) {
    uint32_t n = (uint8_t(bytes[i]) << 16) | (uint8_t(bytes[i + 1]) << 8) | uint8_t(bytes[i + 2]);
    for (int s = 18; s >= 0; s -= 6) out += table[(n >> s) & 63];
  }
  if (i < bytes.size()) {
    uint32_t n = uint8_t(bytes[i]) << 16;
    if (i + 1 < bytes.size()) n |= uint8_t(bytes[i + 1]) << 8;
    out += table[(n >> 18) & 63];
    out += table[(n >> 12) & 63];
    out += i + 1 < bytes.size() ? table[(n >> 6) & 63] : '=';
    out += '=';
  }
  return out;
}

std::string load_viewer_script() {
  std::string path = viewer_bundle_path();
  std::ifstream in(path, std::ios::binary);
  if (!in) fail("{}: viewer script not found: run scripts/build-web.sh (Debian: libjs-three esbuild) or set TREEMESH_VIEWER_JS", path);
  std::ostringstream ss;
  ss << in.rdbuf();
  if (ss.str().empty()) fail("{}: viewer script is empty: rerun scripts/build-web.sh", path);
  return ss.str();
}

std::string make_view_page(const std::string& title, const std::vector<ViewPanel>& panels,
                           const std::string& viewer_script) {
  if (panels.empty()) fail("view: nothing to show");
  nlohmann::json data;
  data["title"] = title;
  data["panels"] = nlohmann::json::array();
  for (const ViewPanel& p : panels) data["panels"].push_back(panel_json(p));
  std::string html;
  html += "<!doctype html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">\n<title>" + escape_html(title) +
          "</title>\n<style>" + kStyle + "</style></head>\n<body>\n<header><h1 id=\"title\"></h1>"
          "<label><input type=\"checkbox\" id=\"wireframe\" checked> wireframe</label>"
          "<span class=\"key\"><span style=\"background:#9aafd7\"></span>front"
          "<span style=\"background:#eb8c3c\"></span>back side"
          "<span style=\"background:#d62828\"></span>flipped vs reference</span>"
          "<span style=\"font-size:12px;color:#666\">drag: orbit, wheel: zoom, right-drag: pan (all views)</span>"
          "</header>\n<div id=\"panels\"></div>\n<pre id=\"render-report\"></pre>\n";
  html += "<script type=\"application/json\" id=\"treemesh-data\">" + escape_script(data.dump()) + "</script>\n";
  html += "<script>" + escape_script(viewer_script) + "</script>\n</body></html>\n";
  return html;
}

std::string make_gallery_page(const std::string& title, const std::vector<GalleryEntry>& entries) {
  std::string html = "<!doctype html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">\n<title>" +
                     escape_html(title) + "</title>\n<style>" + kStyle + "</style></head>\n<body>\n<header><h1>" +
                     escape_html(title) + "</h1></header>\n<div class=\"gallery\">\n";
  for (const GalleryEntry& e : entries) {
    std::string img = "<img alt=\"" + escape_html(e.name) + "\" src=\"data:image/png;base64," + base64_encode(e.png) + "\">";
    if (!e.link.empty()) img = "<a href=\"" + escape_html(e.link) + "\">" + img + "</a>";
    std::string caption = "<b>" + escape_html(e.name) + "</b>";
    for (auto& [k, v] : e.legend.items()) {
      std::string text = v.is_string() ? v.get<std::string>() : v.dump();
      if (v.is_number_float()) text = fmt::format("{:.4f}", v.get<double>());
      caption += "<br>" + escape_html(k) + ": " + escape_html(text);
    }
    html += "<figure>" + img + "<figcaption>" + caption + "</figcaption></figure>\n";
  }
  html += "</div>\n</body></html>\n";
  return html;
}

}  // namespace treemesh::eval
