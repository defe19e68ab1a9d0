#pragma once
// Options that several subcommands share. Each is declared here once, so that its name, help,
// range and default cannot drift apart between commands.
#include <cstdint>

#include <CLI/CLI.hpp>

namespace treemesh::cli {

// --bits N: quantization bits of the grid (5..10); `bits` holds the default. [O(1)]
CLI::Option* add_bits_option(CLI::App& sub, int& bits);

// --points N: surface samples per mesh for the Chamfer distance (EvalOptions::points); `points`
// holds the default. [O(1)]
CLI::Option* add_metric_points_option(CLI::App& sub, int64_t& points);

}  // namespace treemesh::cli
