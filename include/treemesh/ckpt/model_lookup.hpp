#pragma once
// Which weights file a command loads: --model, $TREEMESH_MODEL, the model store, or the
// bundled default found through install_paths.
#include <string>

namespace treemesh {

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

}  // namespace treemesh
