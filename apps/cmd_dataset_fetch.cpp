// `treemesh dataset fetch`: download and unpack the Debian game-mesh packages.
#include <cstdio>

#include "command.hpp"
#include "treemesh/data/fetch.hpp"
#include "treemesh/error.hpp"

namespace {
std::string human(int64_t b) {
  const char* units[] = {"B", "KB", "MB", "GB", "TB"};
  double v = double(b);
  int u = 0;
  while (v >= 1000 && u < 4) v /= 1000, ++u;
  return fmt::format("{:.1f} {}", v, units[u]);
}

const bool registered = treemesh::cli::add_command(
    "dataset fetch", "download and unpack the Debian game-mesh packages (0ad, stk, megaglest, minetest)",
    [](CLI::App& sub) {
      auto opt = std::make_shared<treemesh::FetchOptions>();
      auto sources = std::make_shared<std::string>("0ad,stk,megaglest,minetest");
      sub.add_option("--sources", *sources, "comma-separated sources")->capture_default_str();
      sub.add_option("--dir", opt->dir, "where debs/ and SOURCE/PKG/ go")->capture_default_str();
      sub.add_flag("--keep-archives", opt->keep_archives, "keep 0 A.D.'s 3.2 GB public.zip");
      return [opt, sources] {
        opt->sources.clear();
        std::string s = *sources;
        for (size_t a = 0; a <= s.size();) {
          size_t b = s.find(',', a);
          if (b == std::string::npos) b = s.size();
          if (b > a) opt->sources.push_back(s.substr(a, b - a));
          a = b + 1;
        }
        for (auto& name : opt->sources) treemesh::find_source(name);  // validate first
        auto got = treemesh::fetch_sources(*opt);
        int64_t downloaded = 0, files = 0, bytes = 0;
        std::printf("%-10s %-30s %-28s %10s %10s %8s %10s\n", "source", "package", "version",
                    "deb", "download", "files", "unpacked");
        for (auto& p : got) {
          if (p.downloaded) downloaded += p.deb_bytes;
          files += p.files;
          bytes += p.bytes;
          std::printf("%-10s %-30s %-28s %10s %10s %8lld %10s\n", p.source.c_str(),
                      p.package.c_str(), p.version.c_str(), human(p.deb_bytes).c_str(),
                      p.downloaded ? "new" : "cached", (long long)p.files,
                      human(p.bytes).c_str());
        }
        std::printf("downloaded %s, %lld files (%s) unpacked under %s\n", human(downloaded).c_str(),
                    (long long)files, human(bytes).c_str(), opt->dir.c_str());
        return 0;
      };
    });
}  // namespace
