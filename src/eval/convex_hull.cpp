#include <cstdio>
#include <cstdlib>

#ifdef TREEMESH_HAVE_QHULL
extern "C" {
#include <libqhull_r/qhull_ra.h>
}
#endif

#include "treemesh/error.hpp"
#include "treemesh/eval/baselines.hpp"
#include "treemesh/mesh/vec3.hpp"

namespace treemesh::eval {
using namespace treemesh::vec3;

#ifdef TREEMESH_HAVE_QHULL

Mesh convex_hull(const std::vector<Vec3>& pts) {
  if (pts.size() < 4) fail("convex hull: need at least 4 points (got {})", pts.size());
  std::vector<coordT> coords(3 * pts.size());
  for (size_t i = 0; i < pts.size(); ++i)
    for (int k = 0; k < 3; ++k) coords[3 * i + k] = pts[i][k];
  // qhull reports problems on a FILE*: capture them to give a one-line error.
  char* err_text = nullptr;
  size_t err_size = 0;
  FILE* err = open_memstream(&err_text, &err_size);
  qhT qh_storage;
  qhT* qh = &qh_storage;
  qh_zero(qh, err);
  char flags[] = "qhull Qt";
  int code = qh_new_qhull(qh, 3, static_cast<int>(pts.size()), coords.data(), False, flags, nullptr, err);
  Mesh hull;
  if (code == 0) {
    std::vector<int32_t> remap(pts.size(), -1);
    facetT* facet;
    FORALLfacets {
      if (qh_setsize(qh, facet->vertices) != 3) continue;
      Face f;
      int k = 0;
      vertexT *vertex, **vertexp;
      FOREACHvertex_(facet->vertices) {
        int id = qh_pointid(qh, vertex->point);
        if (remap[id] < 0) {
          remap[id] = static_cast<int32_t>(hull.V.size());
          hull.V.push_back(pts[id]);
        }
        f[k++] = remap[id];
      }
      // Wind each triangle to agree with qhull's outward facet normal.
      Vec3 n = face_cross(hull, f);
      if (n[0] * facet->normal[0] + n[1] * facet->normal[1] + n[2] * facet->normal[2] < 0) std::swap(f[1], f[2]);
      hull.F.push_back(f);
    }
  }
  qh_freeqhull(qh, !qh_ALL);
  int curlong = 0, totlong = 0;
  qh_memfreeshort(qh, &curlong, &totlong);
  std::fclose(err);
  std::string message = err_text ? std::string(err_text, err_size) : std::string();
  std::free(err_text);
  if (code != 0 || hull.F.empty()) {
    auto start = message.find("QH");
    std::string line = start == std::string::npos ? message : message.substr(start);
    line = line.substr(0, line.find('\n'));
    fail("convex hull of {} points failed (flat or degenerate cloud?): {}", pts.size(), line);
  }
  return hull;
}

#else

Mesh convex_hull(const std::vector<Vec3>&) {
  fail("the convex-hull baseline needs qhull, which this build left out (install libqhull-dev and rebuild)");
}
#endif

}  // namespace treemesh::eval
