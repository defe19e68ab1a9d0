#pragma once
// The model store: the published TreeMeshGPT weights, any http(s) address and Hugging Face
// hub files, fetched once into one folder and checked on every later load.
//   DIR = $TREEMESH_MODEL_DIR, else $XDG_CACHE_HOME/treemesh/models, else ~/.cache/treemesh/models
//   DIR/NAME                 the weights; renamed into place only after they validated
//   DIR/NAME.partial         a download in progress: the next fetch resumes it (HTTP Range)
//   DIR/NAME.manifest.json   the file's SHA-256, size, source and address, written when it
//                            was fetched (or first found there): checked on every load
// Specs: "7bit" / "9bit" (the reference's Google Drive files treemeshgpt_7bit.pt /
// treemeshgpt_9bit.pt), "https://HOST/.../FILE" (NAME = FILE), "hf:ORG/REPO/FILE"
// (https://huggingface.co/ORG/REPO/resolve/main/FILE, NAME = ORG--REPO--FILE).
// Validation (a fetched file, or one put there by hand): not an HTML page (Drive's quota and
// virus-scan pages), a weights file in the reference state-dict layout (inspect-model
// --strict), every tensor readable with its checksums, and for 7bit / 9bit that bit depth.
// The published files' hashes are not known in advance: the first file that validates is
// recorded, and later loads must match it.
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "treemesh/util/http_fetch.hpp"

namespace treemesh {

struct PublishedModel {
  std::string name;      // "7bit"
  std::string file;      // "treemeshgpt_7bit.pt"
  std::string drive_id;  // Google Drive file id of the reference's README
  int quant_bits = 7;
};
// The reference's two checkpoints (github.com/sail-sg/TreeMeshGPT, README). [O(1)]
const std::vector<PublishedModel>& published_models();

struct ModelStoreSettings {
  std::string dir;                                  // the model folder
  std::string drive_url = "https://drive.google.com";  // $TREEMESH_DRIVE_URL (tests: a loopback server)
  std::string hub_url = "https://huggingface.co";      // $TREEMESH_HF_ENDPOINT, else $HF_ENDPOINT
  std::string hub_token;                            // $HF_TOKEN: sent to the hub only
  bool offline = false;                             // $TREEMESH_OFFLINE: never download
  HttpOptions http;  // $TREEMESH_FETCH_CONNECT_TIMEOUT, _TIMEOUT (low speed), _RETRIES, _BACKOFF (seconds)
  // One line of what the store is doing; default "fetch: LINE" on stderr.
  std::function<void(const std::string&)> log;
  // From the environment (above). Throws Error naming a variable with a bad value, or when
  // no folder can be named (no $HOME). [O(1)]
  static ModelStoreSettings from_env();
};

// $TREEMESH_MODEL_DIR, else $XDG_CACHE_HOME/treemesh/models, else $HOME/.cache/treemesh/models.
// [O(1)]
std::string default_model_dir();

// What a spec names.
struct ModelSpec {
  std::string spec;           // as given
  std::string file;           // its name in the model folder
  std::string url;            // where it is fetched from
  bool google_drive = false;  // follow Drive's confirmation pages
  bool hub = false;           // a Hugging Face hub file ($HF_TOKEN is sent)
  int quant_bits = 0;         // the bit depth a published name must have (0: any)
};
// True for specs the store resolves: 7bit, 9bit, http:// and https:// addresses, hf:... [O(1)]
bool is_store_spec(const std::string& spec);
// Throws Error for a spec that is none of those or is malformed (hf: without a file, an
// address without a host). [O(n)]
ModelSpec parse_model_spec(const std::string& spec, const ModelStoreSettings& s);

// The validation above, on any file. `read_tensors` also reads every tensor (CRC-32 checked):
// seconds for 1.6 GB, done once when a file enters the store. Never throws for bad content.
struct WeightsVerdict {
  bool ok = false;
  bool html = false;    // an HTML page under a weights name
  std::string verdict;  // one line: what it is, or what is wrong
  std::string format;   // "pytorch-zip", "treemesh-tmw", "safetensors" ("" if unreadable)
  std::string model;    // describe(config) when known
};
WeightsVerdict validate_weights_file(const std::string& path, bool read_tensors, int quant_bits = 0);

struct StoreResult {
  std::string path;    // DIR/NAME
  std::string sha256;  // as recorded in the manifest
  int64_t bytes = 0;
  bool fetched = false;  // downloaded by this call (false: it was there and matched)
};
// Fetches `spec` into the folder unless it is there already (then it is checked against its
// manifest, as a load does); `force` downloads it again (dropping a partial download).
// Throws Error with one line: what failed, the address, and where to put a file fetched by
// hand. [O(download + size)]
StoreResult fetch_model(const std::string& spec, const ModelStoreSettings& s, bool force = false);
// The file to load for `spec`: DIR/NAME checked against its manifest (validated and recorded
// when it has none), else fetched (unless offline). [O(size) for the hash]
StoreResult ensure_model(const std::string& spec, const ModelStoreSettings& s);

// What `model list` shows, one per weights file (and per partial download) in the folder.
struct StoredModel {
  std::string name, path;
  int64_t bytes = 0;
  bool partial = false;     // a NAME.partial download, not yet a model
  bool has_manifest = false;
  std::string sha256;       // recorded ("" without a manifest)
  std::string source, url;  // from the manifest
  bool ok = false;          // validates: layout, and the hash matches when `hash`
  std::string status;       // "ok", or what is wrong, one line
};
// [O(files), plus O(size) each when `hash`]
std::vector<StoredModel> list_models(const ModelStoreSettings& s, bool hash);

}  // namespace treemesh
