#pragma once
// Where treemesh finds its own files at run time: the executable's folder, the installed
// data folder (PREFIX/share/treemesh, found relative to the executable so that a moved
// prefix keeps working), the source tree next to a build, and the viewer bundle (the model
// lookup built on them: ckpt/model_lookup.hpp).
#include <string>

namespace treemesh {

// The running executable's absolute path (/proc/self/exe). [O(1)]
std::string executable_path();

// PREFIX/share/treemesh for an installed treemesh (PREFIX = the executable's folder/..), or
// "" when the executable does not sit in an installed layout. [O(1)]
std::string installed_data_dir();

// The value of environment variable `name`, or null when it is unset or empty. [O(1)]
const char* env_value(const char* name);

// True when `path` is a regular file (or a link to one); false for anything else or an
// error. [O(1)]
bool is_regular_file(const std::string& path);

// The source tree this binary was built from (compile-time path), or "" when it is gone.
// [O(1)]
std::string source_tree_dir();

// The viewer's JavaScript bundle: $TREEMESH_VIEWER_JS, else the installed copy, else the
// source tree's web/dist. Returns the first candidate that exists, or the last one tried.
// [O(1)]
std::string viewer_bundle_path();

}  // namespace treemesh
