// treemesh: the command-line program. Subcommands live in cmd_*.cpp and register themselves.
// Built twice: `treemesh` (no LibTorch, no Open3D: starts in milliseconds) and
// `treemesh-full` (TREEMESH_FULL_BINARY: every command). `treemesh` hands the commands of
// full_commands.hpp over to treemesh-full by exec, with the same arguments.
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <map>
#include <memory>
#include <vector>

#include "command.hpp"
#include "full_commands.hpp"
#include "treemesh/util/printable.hpp"
#include "treemesh/error.hpp"
#include "treemesh/util/install_paths.hpp"
#include "treemesh/util/threads.hpp"
#include "treemesh/version.hpp"

namespace treemesh::cli {
namespace {
struct Entry {
  std::string name, help;
  Setup setup;
};
std::vector<Entry>& registry() {
  static std::vector<Entry> r;
  return r;
}

[[maybe_unused]] bool registered(const std::string& name) {  // the light binary's hand-over only
  return std::any_of(registry().begin(), registry().end(), [&](const Entry& e) { return e.name == name; });
}

#ifndef TREEMESH_FULL_BINARY
// Runs treemesh-full (next to this executable) with our arguments; returns only on failure.
int hand_over_to_full(char** argv, std::string_view command) {
  std::filesystem::path full = std::filesystem::path(executable_path()).parent_path() / "treemesh-full";
  if (::access(full.c_str(), X_OK) != 0) {
    std::fprintf(stderr,
                 "treemesh: error: `%.*s` runs in treemesh-full, which is not next to this program (%s): "
                 "this build has no LibTorch/Open3D part (configure with -DTREEMESH_WITH_TORCH=ON)\n",
                 int(command.size()), command.data(), full.parent_path().c_str());
    return 1;
  }
  set_passive_openmp_env();  // before libgomp is loaded: no re-exec needed there
  ::execv(full.c_str(), argv);
  std::fprintf(stderr, "treemesh: error: cannot run %s: %s\n", full.c_str(), std::strerror(errno));
  return 1;
}
#endif
}  // namespace

bool add_command(const std::string& name, const std::string& help, Setup setup) {
  registry().push_back({name, help, std::move(setup)});
  return true;
}

std::string_view full_command_help(std::string_view name) {
  for (const FullCommand& c : kFullCommands)
    if (c.name == name) return c.help;
  throw std::logic_error("full_command_help: " + std::string(name) + " is not in kFullCommands");
}

std::string_view find_full_command(int argc, char** argv) {
  if (argc < 2) return {};
  std::string_view first = argv[1];
  for (const FullCommand& c : kFullCommands) {
    if (c.name == first) return c.name;
    auto sp = c.name.find(' ');
    if (sp != std::string_view::npos && argc >= 3 && c.name.substr(0, sp) == first && c.name.substr(sp + 1) == argv[2])
      return c.name;
  }
  return {};
}
}  // namespace treemesh::cli

int main(int argc, char** argv) {
  using namespace treemesh::cli;
#ifdef TREEMESH_FULL_BINARY
  treemesh::reexec_with_passive_openmp(argv);  // libgomp reads its wait policy when loaded
#else
  if (std::string_view full = find_full_command(argc, argv); !full.empty() && !registered(std::string(full)))
    return hand_over_to_full(argv, full);
  // --help lists the full commands too; they never run here (handed over above).
  for (const FullCommand& c : kFullCommands)
    if (!registered(std::string(c.name)))
      add_command(std::string(c.name), std::string(c.help), [hidden = c.help.empty()](CLI::App& sub) {
        sub.allow_extras()->prefix_command();
        if (hidden) sub.group("");
        return Runner([] { return 1; });
      });
#endif
  CLI::App app{"treemesh: artist-style triangle meshes from point clouds (TreeMeshGPT)"};
  app.set_version_flag("--version", std::string(treemesh::kVersion));
  app.require_subcommand(1);
  auto entries = registry();
  std::sort(entries.begin(), entries.end(), [](auto& a, auto& b) { return a.name < b.name; });
  std::map<std::string, CLI::App*> groups;
  std::vector<std::pair<CLI::App*, Runner>> runners;
  for (auto& e : entries) {
    CLI::App* parent = &app;
    std::string leaf = e.name;
    if (auto sp = e.name.find(' '); sp != std::string::npos) {
      std::string group = e.name.substr(0, sp);
      leaf = e.name.substr(sp + 1);
      auto& g = groups[group];
      if (!g) {
        g = app.add_subcommand(group, group + " subcommands");
        g->require_subcommand(1);
      }
      parent = g;
    }
    CLI::App* sub = parent->add_subcommand(leaf, e.help);
    runners.emplace_back(sub, e.setup(*sub));
  }
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    if (e.get_exit_code() == 0) return app.exit(e);  // --help, --help-all, --version
    // Usage errors: one line with the same prefix as runtime errors, exit 2 (as getopt tools).
    std::fprintf(stderr, "treemesh: error: %s (run with --help for usage)\n", treemesh::printable(e.what()).c_str());
    return 2;
  }
  try {
    for (auto& [sub, run] : runners)
      if (sub->parsed()) return run();
  } catch (const UsageError& e) {
    std::fprintf(stderr, "treemesh: error: %s (run with --help for usage)\n", treemesh::printable(e.what()).c_str());
    return 2;
  } catch (const std::exception& e) {
    // Messages quote file contents (key names, member names): one line, no control codes.
    std::fprintf(stderr, "treemesh: error: %s\n", treemesh::printable(e.what()).c_str());
    return 1;
  }
  return 0;
}
