// treemesh: the command-line program. Subcommands live in cmd_*.cpp and register themselves.
#include <algorithm>
#include <cstdio>
#include <map>
#include <memory>
#include <vector>

#include "command.hpp"
#include "treemesh/error.hpp"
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
}  // namespace

bool add_command(const std::string& name, const std::string& help, Setup setup) {
  registry().push_back({name, help, std::move(setup)});
  return true;
}
}  // namespace treemesh::cli

int main(int argc, char** argv) {
  using namespace treemesh::cli;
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
    return app.exit(e);
  }
  try {
    for (auto& [sub, run] : runners)
      if (sub->parsed()) return run();
  } catch (const treemesh::Error& e) {
    std::fprintf(stderr, "treemesh: error: %s\n", e.what());
    return 1;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "treemesh: error: %s\n", e.what());
    return 1;
  }
  return 0;
}
