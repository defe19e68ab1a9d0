#pragma once
// The commands that live in `treemesh-full`, the second executable: those that load LibTorch
// (the model) or Open3D (surface reconstruction). Keeping them out of `treemesh` lets every
// other command start in milliseconds instead of loading ~330 shared libraries. `treemesh`
// lists these in --help and hands them over to treemesh-full (exec, same arguments);
// treemesh-full registers them under the same names with these help lines. One table, so
// that the two executables cannot disagree.
#include <string_view>

namespace treemesh::cli {

struct FullCommand {
  std::string_view name;  // "generate", or "bench decode" for a nested one
  std::string_view help;
};

inline constexpr FullCommand kFullCommands[] = {
    {"generate", "generate meshes from point clouds or meshes' surfaces (default model if no --model)"},
    {"complete", "complete a partial mesh: its faces kept exactly, the rest generated from the whole object's points"},
    {"remesh", "regenerate a region of a mesh (--region faces or --box), keeping every other face exactly"},
    {"train", "Train a TreeMeshGPT model from a dataset (resumable; data-parallel via RANK/WORLD_SIZE)"},
    {"score", "teacher-forced loss and perplexity of meshes under a model (--by-target: what it has learned)"},
    {"bench decode", "decode tokens/s after a 2048-token prefix (random weights)"},
    {"bench train", "training tokens/s in bf16 and fp32, GFLOP/s against measured GEMM peaks, and time per phase"},
    {"bench quality", "baselines + generations vs references: report folder with tables, renders, pages"},
    {"bench-quality", ""},  // the old spelling of `bench quality`, hidden from --help
    {"baseline", "build a baseline mesh: decimate | poisson | ball-pivot | hull"},
};

// The help line of a command in the table; throws std::logic_error for a name not in it. [O(1)]
std::string_view full_command_help(std::string_view name);

// The name of the table's command that argv (after the program name) invokes, or "" when it
// names none: "generate ...", "bench decode ...". [O(1)]
std::string_view find_full_command(int argc, char** argv);

}  // namespace treemesh::cli
