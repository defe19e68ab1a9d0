#pragma once
// Where treemesh finds its own files at run time: the executable's folder, the installed
// data folder (PREFIX/share/treemesh, found relative to the executable so that a moved
// prefix keeps working), the source tree next to a build, and the default model.
#include <string>

namespace treemesh {

// The running executable's absolute path (/proc/self/exe). [O(1)]
std::string executable_path();

// PREFIX/share/treemesh for an installed treemesh (PREFIX = the executable's folder/..), or
// "" when the executable does not sit in an installed layout. [O(1)]
std::string installed_data_dir();

// The source tree this binary was built from (compile-time path), or "" when it is gone.
// [O(1)]
std::string source_tree_dir();

// A model given on the command line, resolved to a file.
struct ModelChoice {
  std::string path;    // the file to load, or a random:PRESET spec as given
  std::string source;  // how it was chosen: "--model", "$TREEMESH_MODEL", "installed default",
                       // "source tree default", "$TREEMESH_MODEL_DIR" / "the model folder"
                       // (the model store), "fetched into ..." (downloaded just now)
};

// Resolves --model: `given` (a path, random:PRESET[:SEED], or a model-store spec: 7bit /
// 9bit, an http(s) address, hf:ORG/REPO/FILE, found in the model folder - $TREEMESH_MODEL_DIR,
// default ~/.cache/treemesh/models - and checked against its manifest, or fetched into it
// when missing: ckpt/model_store.hpp), else $TREEMESH_MODEL, else the installed default
// (share/treemesh/models/default/model.tmw), else the source tree's models/default/model.tmw.
// Throws Error naming every place looked in when nothing is found, or what a fetch or check
// found wrong. [O(1) file checks; a store file: O(size) for its hash, or the download]
ModelChoice resolve_model(const std::string& given);

// The viewer's JavaScript bundle: $TREEMESH_VIEWER_JS, else the installed copy, else the
// source tree's web/dist. Returns the first candidate that exists, or the last one tried.
// [O(1)]
std::string viewer_bundle_path();

}  // namespace treemesh
