#pragma once
// Surface point sampling: uniform by area (what the reference trains and evaluates with) and
// farthest-point sampling (the reference's alternative 4096-point input).
#include <cstdint>
#include <vector>

#include "treemesh/mesh/mesh.hpp"

namespace treemesh {

// n points uniformly distributed over the surface (triangle picked by area, then uniform
// barycentric coordinates). Deterministic for a seed. Throws Error when the mesh has no
// area. Optional `face_of` receives the source face of each point. [O(F + n log F)]
std::vector<Vec3> sample_surface_points(const Mesh& m, int64_t n, uint64_t seed,
                                        std::vector<int32_t>* face_of = nullptr);

// Indices of k points chosen by farthest-point sampling, starting at `first`. [O(n k)]
std::vector<int32_t> farthest_point_sample(const std::vector<Vec3>& points, int64_t k,
                                           int32_t first = 0);

// Adds N(0, sigma^2) noise to every coordinate. [O(n)]
void add_gaussian_noise(std::vector<Vec3>& points, double sigma, uint64_t seed);

}  // namespace treemesh
