// Output folders written whole through OUT.partial (see staging_folder.hpp).
#include "treemesh/util/staging_folder.hpp"

#include <unistd.h>

#include "treemesh/error.hpp"
#include "treemesh/util/file_io.hpp"

namespace treemesh {

namespace {
constexpr const char* kStagingMarker = ".treemesh-staging";
}  // namespace

StagingFolder staging_folder_for(const std::string& out) {
  StagingFolder s;
  s.out = std::filesystem::path(out).lexically_normal();
  if (!s.out.has_filename()) s.out = s.out.parent_path();
  s.partial = s.out;
  s.partial += ".partial";
  return s;
}

void begin_staging_folder(const StagingFolder& s, const std::string& command, bool resume) {
  namespace fs = std::filesystem;
  std::error_code ec;
  if (fs::exists(s.partial, ec) && !fs::exists(s.partial / kStagingMarker, ec))
    fail("{}: exists and was not made by {}: move it away or choose another output", s.partial.string(), command);
  if (!resume) fs::remove_all(s.partial);
  fs::create_directories(s.partial);
  write_file_atomic((s.partial / kStagingMarker).string(),
                    fmt::format("a folder being written by treemesh {}; renamed over {} when done\n", command,
                                s.out.filename().string()));
}

void finish_staging_folder(const StagingFolder& s) {
  namespace fs = std::filesystem;
  std::error_code ec;
  fs::remove(s.partial / kStagingMarker, ec);
  fs::path old = s.out;
  old += fmt::format(".old-{}", ::getpid());
  const bool had = fs::exists(s.out, ec);
  if (had) {
    fs::rename(s.out, old, ec);
    if (ec)
      fail("{}: cannot be replaced ({}; a mount point or a link?): the new folder is complete in {}", s.out.string(),
           ec.message(), s.partial.string());
  }
  fs::rename(s.partial, s.out, ec);
  if (ec) {
    std::error_code back;
    if (had) fs::rename(old, s.out, back);
    fail("{}: cannot rename {} to it ({}): the new folder is complete there", s.out.string(), s.partial.string(),
         ec.message());
  }
  if (had) fs::remove_all(old, ec);
}

void drop_staging_folder(const StagingFolder& s) noexcept {
  std::error_code ec;
  std::filesystem::remove_all(s.partial, ec);
}

}  // namespace treemesh
