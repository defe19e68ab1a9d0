#pragma once
// Helpers shared by the tests (core, and header-only parts used by tests/torch too): paths to
// shared data and fixtures, face sets that ignore order, guarded byte buffers.
#include <array>
#include <set>
#include <string>
#include <string_view>
#include <vector>

#include "treemesh/mesh/mesh.hpp"
#include "treemesh/mesh/quantize.hpp"
#include "primitives.hpp"

namespace treemesh::test {

// The paths of this build (test_util.cpp reads them from the generated build_paths.h, so that
// no other test's compile line names a folder: ccache hits across clones and folders).
std::string shared_dir();    // ../shared beside the source tree
std::string fixtures_dir();  // tests/fixtures
std::string cli();           // the light `treemesh` of this build
std::string build_dir();     // the CMake build folder

// The three real game meshes of fixtures/dataset/real (PMD, G3D, SPM from Debian packages).
inline std::vector<std::string> real_game_meshes() {
  const std::string d = fixtures_dir() + "/dataset/real/";
  return {d + "0ad_kart_s_wall_s.pmd", d + "megaglest_stone3.g3d", d + "stk_tire.spm"};
}

// A face as its three corner positions, rotated so that the smallest corner comes first (the
// cyclic order, i.e. the winding, is kept). [O(1)]
using PositionFace = std::array<IVec3, 3>;
inline PositionFace position_face(const std::vector<IVec3>& V, const Face& f) {
  PositionFace p{V[f[0]], V[f[1]], V[f[2]]};
  int m = 0;
  for (int i = 1; i < 3; ++i)
    if (p[i] < p[m]) m = i;
  return {p[m], p[(m + 1) % 3], p[(m + 2) % 3]};
}
// V  #V grid positions, F  #F by 3 indices into V: the faces as positions, so that two meshes
// compare equal when they have the same faces with the same winding, whatever the order of
// faces and vertices. [O(F log F)]
inline std::multiset<PositionFace> position_faces(const std::vector<IVec3>& V, const std::vector<Face>& F) {
  std::multiset<PositionFace> s;
  for (auto& f : F) s.insert(position_face(V, f));
  return s;
}

// The faces of `m` (normalized) that land on the `bits` grid on one of `faces` (over grid
// vertices V, same winding), in m's own corner order: a partial mesh of exactly those faces,
// which tokenizes as the whole does (the tokenizer's face order depends on how each face's
// corners are listed, so a face rewritten from grid ids would sort elsewhere). [O(F log F)]
inline Mesh faces_landing_on(const Mesh& m, int bits, const std::vector<IVec3>& V, const std::vector<Face>& faces) {
  const std::multiset<PositionFace> wanted = position_faces(V, faces);
  Mesh out;
  out.V = m.V;
  for (const Face& f : m.F) {
    std::vector<IVec3> grid;
    for (int32_t c : f) grid.push_back({quantize_coord(m.V[c][0], bits), quantize_coord(m.V[c][1], bits), quantize_coord(m.V[c][2], bits)});
    if (wanted.count(position_face(grid, {0, 1, 2}))) out.F.push_back(f);
  }
  return out;
}

// Runs a shell command, returns exit status; stdout+stderr go to *output.
int run(const std::string& cmd, std::string* output = nullptr);
std::string temp_dir();  // fresh per call
// Runs a shell command (stdout+stderr read line by line) and sends it `sig` once a line
// containing `marker` has been printed: an interrupt at a known point of the run, not after a
// fixed delay that a slower machine overruns. Returns the exit status as run() does (128 + N
// for signal N), or -1 when no such line came within `seconds` (the process is then killed).
int run_and_signal_at_line(const std::string& cmd, const std::string& marker, int sig, int seconds,
                           std::string* output = nullptr);

// A copy of some bytes placed so that they end exactly where an unreadable page begins:
// reading one byte past the end faults at once, with or without a sanitizer (an exact-size
// heap buffer is caught only under ASan). [O(size)]
class GuardedBytes {
 public:
  explicit GuardedBytes(std::string_view bytes);
  ~GuardedBytes();
  GuardedBytes(const GuardedBytes&) = delete;
  GuardedBytes& operator=(const GuardedBytes&) = delete;
  std::string_view view() const { return {data_, size_}; }

 private:
  char* map_ = nullptr;
  size_t map_size_ = 0;
  const char* data_ = nullptr;
  size_t size_ = 0;
};

}  // namespace treemesh::test
