#pragma once
// Subcommand registry. Each apps/cmd_*.cpp (or apps/torch/cmd_*.cpp) registers itself with
//   static const bool registered = treemesh::cli::add_command("inspect", "one-line help",
//       [](CLI::App& sub) { ...add options...; return [=] { ...run...; return 0; }; });
// A name with a space ("bench tokenize") is nested under its first word.
// Run callbacks throw treemesh::Error for bad input; main prints it as one line, exit 1.
#include <functional>
#include <string>

#include <CLI/CLI.hpp>

namespace treemesh::cli {

using Runner = std::function<int()>;
using Setup = std::function<Runner(CLI::App& sub)>;

bool add_command(const std::string& name, const std::string& help, Setup setup);

}  // namespace treemesh::cli
