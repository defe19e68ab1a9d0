#pragma once
// Procedural low-poly meshes of the kinds artists make (boxes, prisms, spheres, nuts, stairs,
// voxel unions, small scenes), for a curriculum a small model can master. Each mesh is a
// pure function of (family, seed): closed, manifold, wound outward (positive signed volume
// per part), at most kSynthMaxFaces faces, and clean at 7 bits (quantizing its normalized
// copy welds no vertex and drops no face) and tokenizable. Seeds from kSynthHeldOutSeed on
// are the held-out range: training sources never draw them.
//   Mesh m = synth_mesh(SynthFamily::HexNut, 42);
//   auto src = make_synth_source(parse_synth_families("all"), 0, 1000000);
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "treemesh/data/training_sample.hpp"
#include "treemesh/mesh/mesh.hpp"

namespace treemesh {

enum class SynthFamily {
  Box, BevelBox, Prism, Antiprism, Cylinder, Pyramid, Cone, Frustum,
  UvSphere, IcoSphere, Capsule, Torus, HexNut, Washer,
  Stairs, LBeam, TBeam, UChannel, Voxels, Scene,
};

inline constexpr int64_t kSynthMaxFaces = 400;
inline constexpr uint64_t kSynthHeldOutSeed = uint64_t(1) << 40;

// Every family, in declaration order, and its lower-case name ("box", "bevel-box", ...).
const std::vector<SynthFamily>& synth_families();
std::string synth_family_name(SynthFamily f);
// "all", or a comma-separated list of family names. Throws Error naming an unknown family
// and listing the known ones. [O(list)]
std::vector<SynthFamily> parse_synth_families(const std::string& list);

inline bool synth_seed_is_held_out(uint64_t seed) { return seed >= kSynthHeldOutSeed; }

struct SynthInfo {
  int attempts = 1;  // draws until one passed the checks (each from mix_seed(seed, attempt))
  int parts = 1;     // separate components
};

// The mesh of (family, seed), with a random non-uniform scale, rotation and placement.
// Throws Error only if 64 draws in a row fail the checks (not seen in practice).
// [O(faces log faces) per draw]
Mesh synth_mesh(SynthFamily family, uint64_t seed, SynthInfo* info = nullptr);

// Why `m` is not a valid synthetic mesh ("" when it is): not closed, not manifold, wound
// inward, over kSynthMaxFaces, or changed by 7-bit quantization. [O(F log F)]
std::string synth_check(const Mesh& m);

// Item i is family families[i % n] with seed first_seed + i / n (n = families.size()); with
// first_seed below kSynthHeldOutSeed, every seed must stay below it (throws Error otherwise).
// Meshes are made on demand (thread-safe). [O(1)]
std::unique_ptr<MeshSource> make_synth_source(std::vector<SynthFamily> families,
                                              uint64_t first_seed, int64_t count);

}  // namespace treemesh
