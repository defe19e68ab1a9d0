#pragma once
// Output folders written whole (dataset build, merge and export): see StagingFolder.
#include <filesystem>
#include <string>

namespace treemesh {

// A folder written whole: a command writes into OUT.partial beside OUT and renames it over
// OUT at the end (finish_staging_folder), so a full disk or a kill never leaves a half-filled
// folder under the final name, and an existing OUT stays readable until the new one is
// complete. A marker file (.treemesh-staging) says the partial folder is treemesh's: one of
// that name without it is the user's, and is neither deleted nor adopted.
struct StagingFolder {
  std::filesystem::path out;      // OUT, without a trailing separator
  std::filesystem::path partial;  // OUT.partial
};

// The two paths for an output folder `out` ("OUT/" is OUT: OUT.partial lies beside it, not
// in it). Touches nothing. [O(1)]
StagingFolder staging_folder_for(const std::string& out);

// Creates s.partial; `command` names the command in errors ("dataset build"). A stale
// OUT.partial of an earlier run is removed first (a fresh start) unless `resume`. Throws
// Error "OUT.partial: exists and was not made by COMMAND ..." for a user's folder.
// [O(1), O(stale folder) to remove it]
void begin_staging_folder(const StagingFolder& s, const std::string& command, bool resume);

// Puts the finished OUT.partial in place of OUT: OUT goes to a name of this process's own
// (OUT.old-PID), the new folder takes its name, the old one is removed; if the second rename
// fails, OUT is put back. Throws Error saying where the complete folder was left.
// [O(1) renames, O(old OUT) removal]
void finish_staging_folder(const StagingFolder& s);

// Removes OUT.partial after a failure that leaves nothing worth resuming. Never throws. [O(folder)]
void drop_staging_folder(const StagingFolder& s) noexcept;

}  // namespace treemesh
