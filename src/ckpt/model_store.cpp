// The model store (see model_store.hpp): specs, the folder, validation, manifests.
#include "treemesh/ckpt/model_store.hpp"

#include <fcntl.h>
#include <unistd.h>

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <system_error>

#include <nlohmann/json.hpp>

#include "treemesh/ckpt/weights_source.hpp"
#include "treemesh/error.hpp"
#include "treemesh/mesh/io.hpp"
#include "treemesh/util/json_limits.hpp"
#include "treemesh/util/sha256.hpp"

namespace fs = std::filesystem;

namespace treemesh {
namespace {

constexpr const char* kManifestSuffix = ".manifest.json";
constexpr const char* kPartialSuffix = ".partial";

const char* env_or_null(const char* name) {
  const char* v = std::getenv(name);
  return v && *v ? v : nullptr;
}

// A non-negative number from $NAME, or `fallback` when unset; Error for anything else. [O(1)]
double env_number(const char* name, double fallback) {
  const char* v = env_or_null(name);
  if (!v) return fallback;
  char* end = nullptr;
  const double x = std::strtod(v, &end);
  if (!end || *end != 0 || !(x >= 0) || x > 1e6) fail("${}={}: not a number of seconds / retries (0 or more)", name, v);
  return x;
}

bool ends_with(const std::string& s, const std::string& suffix) {
  return s.size() >= suffix.size() && s.compare(s.size() - suffix.size(), suffix.size(), suffix) == 0;
}

// Letters, digits, '.', '_' and '-' kept, anything else '_'; never "", "." or "..". [O(n)]
std::string safe_name(std::string_view s) {
  std::string r;
  for (char c : s) r += (std::isalnum(static_cast<unsigned char>(c)) || c == '.' || c == '_' || c == '-') ? c : '_';
  if (r.empty() || r == "." || r == "..") r = "model";
  if (r[0] == '.') r[0] = '_';  // no hidden files
  return r;
}

std::string host_of(const std::string& url) {
  const size_t p = url.find("://");
  if (p == std::string::npos) return "";
  std::string h = url.substr(p + 3, url.find_first_of("/?#", p + 3) - p - 3);
  if (size_t at = h.rfind('@'); at != std::string::npos) h = h.substr(at + 1);
  if (size_t colon = h.rfind(':'); colon != std::string::npos && h.find(']') == std::string::npos) h.resize(colon);
  return h;
}

// The value of ?NAME= in an address ("" when absent). [O(n)]
std::string query_value(const std::string& url, const std::string& name) {
  const size_t q = url.find('?');
  if (q == std::string::npos) return "";
  std::string_view qs = std::string_view(url).substr(q + 1, url.find('#', q) - q - 1);
  while (!qs.empty()) {
    const size_t amp = qs.find('&');
    std::string_view kv = qs.substr(0, amp);
    if (kv.substr(0, name.size() + 1) == name + "=") return url_unescape(kv.substr(name.size() + 1), false);
    qs = amp == std::string_view::npos ? std::string_view() : qs.substr(amp + 1);
  }
  return "";
}

void say(const ModelStoreSettings& s, const std::string& line) {
  if (s.log) {
    s.log(line);
  } else {
    std::fprintf(stderr, "fetch: %s\n", line.c_str());
    std::fflush(stderr);
  }
}

std::string utc_now() {
  std::time_t t = std::time(nullptr);
  std::tm tm{};
  gmtime_r(&t, &tm);
  char buf[32];
  std::strftime(buf, sizeof buf, "%Y-%m-%dT%H:%M:%SZ", &tm);
  return buf;
}

int64_t size_of(const std::string& path) {
  std::error_code ec;
  const auto n = fs::file_size(path, ec);
  return ec ? -1 : int64_t(n);
}

// Where a file fetched by hand goes, and from where, for the end of an error line. [O(1)]
std::string by_hand(const ModelSpec& m, const std::string& dest) {
  std::string how = m.url;
  if (m.google_drive) {
    const std::string id = query_value(m.url, "id");
    if (!id.empty()) how = fmt::format("https://drive.google.com/uc?id={} (a browser, or `gdown {}`)", id, id);
  }
  return fmt::format("download {} by hand and put it at {}", how, dest);
}

// Records what DEST is (manifest beside it, written atomically). [O(1)]
void write_manifest(const std::string& dest, const ModelSpec& m, const std::string& sha, int64_t bytes,
                    const WeightsVerdict& v, const std::string& how) {
  nlohmann::json j;
  j["file"] = fs::path(dest).filename().string();
  j["sha256"] = sha;
  j["bytes"] = bytes;
  j["source"] = m.spec;
  j["url"] = m.url;
  j["format"] = v.format;
  j["model"] = v.model;
  j["recorded"] = utc_now();
  j["how"] = how;  // "fetched" or "found in the model folder"
  write_file_atomic(dest + kManifestSuffix, j.dump(1) + "\n");
}

struct Manifest {
  bool present = false;
  nlohmann::json j;
};

// DEST's manifest: absent, or parsed and checked for its two fields. Throws Error for a
// manifest that is not one. [O(1)]
Manifest read_manifest(const std::string& dest) {
  Manifest m;
  const std::string path = dest + kManifestSuffix;
  std::error_code ec;
  if (!fs::exists(path, ec)) return m;
  const std::string text = read_file(path);
  m.j = parse_untrusted_json(text, path);
  if (!m.j.is_object() || !m.j.contains("sha256") || !m.j["sha256"].is_string() || !m.j.contains("bytes") ||
      !m.j["bytes"].is_number_integer())
    fail("{}: not a treemesh model manifest (no sha256 / bytes); delete it and the file is recorded again", path);
  m.present = true;
  return m;
}

// The manifest's checks on a present DEST: its size, then its SHA-256 (or, without a
// manifest, the full validation, after which its hash is recorded). Throws Error. [O(size)]
StoreResult check_present(const std::string& dest, const ModelSpec& m, const ModelStoreSettings& s) {
  StoreResult r;
  r.path = dest;
  r.bytes = size_of(dest);
  const Manifest man = read_manifest(dest);
  if (!man.present) {
    say(s, fmt::format("{} has no manifest (put there by hand?): checking it before first use", dest));
    const WeightsVerdict v = validate_weights_file(dest, true, m.quant_bits);
    if (!v.ok)
      fail("{}: {}; delete it and run `treemesh model fetch {}`, or put the right file there", dest, v.verdict, m.spec);
    r.sha256 = sha256_file(dest);
    write_manifest(dest, m, r.sha256, r.bytes, v, "found in the model folder");
    say(s, fmt::format("{}: {}, {}; sha256 {} recorded in {}{}", dest, v.format, v.model, r.sha256, dest, kManifestSuffix));
    return r;
  }
  if (!m.google_drive && !m.hub && man.j.value("url", m.url) != m.url)  // another address, same name
    fail("{} was fetched from {}, not {}; delete it (and {}{}) first", dest, man.j.value("url", std::string()), m.url,
         dest, kManifestSuffix);
  const std::string recorded = man.j["sha256"].get<std::string>();
  const int64_t bytes = man.j["bytes"].get<int64_t>();
  const std::string when = man.j.value("recorded", std::string("?"));
  const std::string fix = fmt::format("run `treemesh model fetch --force {}`, or delete it and its manifest", m.spec);
  if (bytes != r.bytes)
    fail("{}: {} bytes, but {}{} recorded {} bytes on {}: the file changed since; {}", dest, r.bytes, dest,
         kManifestSuffix, bytes, when, fix);
  if (r.bytes > (int64_t(100) << 20))  // seconds for the published files: say why the wait
    say(s, fmt::format("checking the SHA-256 of {} ({:.2f} GB) against its manifest", dest, r.bytes / 1e9));
  r.sha256 = sha256_file(dest);
  if (r.sha256 != recorded)
    fail("{}: SHA-256 {} does not match {} recorded in {}{} on {}: the file changed since; {}", dest, r.sha256,
         recorded, dest, kManifestSuffix, when, fix);
  return r;
}

// Creates the model folder; Error naming it and the way out. [O(1)]
void make_dir(const std::string& dir) {
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (ec || !fs::is_directory(dir))
    fail("cannot create the model folder {}: {}; set $TREEMESH_MODEL_DIR to a writable folder", dir,
         ec ? ec.message() : "not a folder");
}

// Makes a rename durable (the folder's entry). [O(1)]
void sync_dir(const std::string& dir) {
  int fd = ::open(dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (fd >= 0) {
    ::fsync(fd);
    ::close(fd);
  }
}

}  // namespace

const std::vector<PublishedModel>& published_models() {
  static const std::vector<PublishedModel> m = {
      {"7bit", "treemeshgpt_7bit.pt", "1IERM76szBQq9oAMoFw1Sbgp3kx97_Kib", 7},
      {"9bit", "treemeshgpt_9bit.pt", "19Auv48x7kgoODRS7dij8QijWzDqRjq97", 9},
  };
  return m;
}

std::string default_model_dir() {
  if (const char* d = env_or_null("TREEMESH_MODEL_DIR")) return d;
  if (const char* x = env_or_null("XDG_CACHE_HOME")) return (fs::path(x) / "treemesh" / "models").string();
  if (const char* h = env_or_null("HOME")) return (fs::path(h) / ".cache" / "treemesh" / "models").string();
  fail("no model folder: set $TREEMESH_MODEL_DIR (neither $XDG_CACHE_HOME nor $HOME is set)");
}

ModelStoreSettings ModelStoreSettings::from_env() {
  ModelStoreSettings s;
  s.dir = default_model_dir();
  if (const char* v = env_or_null("TREEMESH_DRIVE_URL")) s.drive_url = v;
  if (const char* v = env_or_null("TREEMESH_HF_ENDPOINT"))
    s.hub_url = v;
  else if (const char* h = env_or_null("HF_ENDPOINT"))
    s.hub_url = h;
  if (const char* t = env_or_null("HF_TOKEN")) s.hub_token = t;
  if (const char* o = env_or_null("TREEMESH_OFFLINE")) s.offline = std::string(o) != "0";
  s.http.connect_timeout_s = long(env_number("TREEMESH_FETCH_CONNECT_TIMEOUT", double(s.http.connect_timeout_s)));
  s.http.low_speed_time_s = long(env_number("TREEMESH_FETCH_TIMEOUT", double(s.http.low_speed_time_s)));
  s.http.retries = int(env_number("TREEMESH_FETCH_RETRIES", s.http.retries));
  s.http.backoff_s = env_number("TREEMESH_FETCH_BACKOFF", s.http.backoff_s);
  if (s.http.connect_timeout_s < 1) s.http.connect_timeout_s = 1;  // 0 would mean libcurl's default
  if (s.http.low_speed_time_s < 1) s.http.low_speed_time_s = 1;
  return s;
}

bool is_store_spec(const std::string& spec) {
  for (const auto& p : published_models())
    if (spec == p.name) return true;
  return spec.rfind("https://", 0) == 0 || spec.rfind("http://", 0) == 0 || spec.rfind("hf:", 0) == 0;
}

ModelSpec parse_model_spec(const std::string& spec, const ModelStoreSettings& s) {
  ModelSpec m;
  m.spec = spec;
  auto trim = [](std::string u) {
    while (!u.empty() && u.back() == '/') u.pop_back();
    return u;
  };
  for (const auto& p : published_models())
    if (spec == p.name) {
      m.file = p.file;
      m.url = fmt::format("{}/uc?export=download&id={}", trim(s.drive_url), p.drive_id);
      m.google_drive = true;
      m.quant_bits = p.quant_bits;
      return m;
    }
  if (spec.rfind("hf:", 0) == 0) {
    // hf:ORG/REPO/FILE, FILE maybe in sub-folders of the repository
    std::vector<std::string> parts;
    std::string_view rest = std::string_view(spec).substr(3);
    while (!rest.empty()) {
      const size_t slash = rest.find('/');
      parts.emplace_back(rest.substr(0, slash));
      rest = slash == std::string_view::npos ? std::string_view() : rest.substr(slash + 1);
    }
    const bool bad_part = std::any_of(parts.begin(), parts.end(), [](const std::string& p) {
      return p.empty() || p == "." || p == ".." || p.find_first_of("?#\\") != std::string::npos;
    });
    if (parts.size() < 3 || bad_part)
      fail("--model {}: a hub file is hf:ORG/REPO/FILE (e.g. hf:someone/treemeshgpt/model.safetensors)", spec);
    std::string path, name;
    for (size_t i = 0; i < parts.size(); ++i) {
      path += (i ? "/" : "") + url_escape(parts[i]);
      name += (i ? "--" : "") + parts[i];
    }
    const size_t after_repo = url_escape(parts[0]).size() + 1 + url_escape(parts[1]).size();
    m.url = fmt::format("{}/{}/resolve/main{}", trim(s.hub_url), path.substr(0, after_repo), path.substr(after_repo));
    m.file = safe_name(name);
    m.hub = true;
    return m;
  }
  if (spec.rfind("https://", 0) == 0 || spec.rfind("http://", 0) == 0) {
    const std::string host = host_of(spec);
    if (host.empty()) fail("--model {}: an address without a host", spec);
    m.url = spec;
    const size_t start = spec.find("://") + 3;
    std::string path = spec.substr(start, spec.find_first_of("?#", start) - start);
    const size_t slash = path.find('/');
    path = slash == std::string::npos ? "" : path.substr(slash);
    if (host == "drive.google.com" || host == "docs.google.com") {  // a Drive link given as is
      m.google_drive = true;
      std::string id = query_value(spec, "id");
      if (id.empty() && path.rfind("/file/d/", 0) == 0) id = path.substr(8, path.find('/', 8) - 8);
      if (!id.empty()) {
        m.url = fmt::format("https://drive.google.com/uc?export=download&id={}", url_escape(id));
        m.file = safe_name("gdrive-" + id);
        return m;
      }
    }
    m.file = safe_name(url_unescape(path.substr(path.rfind('/') + 1), false));
    return m;
  }
  fail("--model {}: not 7bit, 9bit, an http(s) address or hf:ORG/REPO/FILE", spec);
}

WeightsVerdict validate_weights_file(const std::string& path, bool read_tensors, int quant_bits) {
  WeightsVerdict v;
  {
    std::ifstream f(path, std::ios::binary);
    if (!f) {
      v.verdict = fmt::format("cannot open: {}", std::strerror(errno));
      return v;
    }
    std::string head(64 << 10, '\0');
    f.read(head.data(), std::streamsize(head.size()));
    head.resize(size_t(f.gcount()));
    if (looks_like_html(head)) {
      const std::string what = html_page_summary(head);
      v.html = true;
      v.verdict = fmt::format(
          "an HTML page{}, not weights: Google Drive answers with such a page when a file's download quota is "
          "exceeded or to confirm its virus scan, and a browser or wget saved it under this name",
          what.empty() ? "" : " ('" + what + "')");
      return v;
    }
  }
  try {
    WeightsSource src = WeightsSource::open(path);
    v.format = src.format_name();
    const ReferenceLayoutCheck check = check_reference_layout(src);
    if (check.has_config) v.model = describe(check.config);
    if (!check.ok) {
      v.verdict = "not the reference TreeMeshGPT layout: " + check.verdict;
      return v;
    }
    if (quant_bits > 0 && check.config.quant_bits != quant_bits) {
      v.verdict = fmt::format("a {}-bit model ({}), not the {}-bit one", check.config.quant_bits, v.model, quant_bits);
      return v;
    }
    if (read_tensors) read_every_tensor(src);
    v.ok = true;
    v.verdict = fmt::format("{}, {}: {}", v.format, v.model, check.verdict);
  } catch (const Error& e) {
    v.verdict = e.what();
  }
  return v;
}

StoreResult fetch_model(const std::string& spec, const ModelStoreSettings& s, bool force) {
  const ModelSpec m = parse_model_spec(spec, s);
  const std::string dest = (fs::path(s.dir) / m.file).string();
  const std::string partial = dest + kPartialSuffix;
  std::error_code ec;
  if (!force && fs::exists(dest, ec)) {
    say(s, fmt::format("{} is there already: checking it against its manifest", dest));
    StoreResult r = check_present(dest, m, s);
    say(s, fmt::format("{}: ok, sha256 {} (`--force` downloads it again)", dest, r.sha256));
    return r;
  }
  if (!http_available())
    fail("cannot fetch {}: this treemesh was built without libcurl (Debian: libcurl4-openssl-dev, then build again); {}",
         spec, by_hand(m, dest));
  if (s.offline) fail("cannot fetch {}: $TREEMESH_OFFLINE is set; {}", spec, by_hand(m, dest));
  make_dir(s.dir);
  if (force) {
    fs::remove(partial, ec);
  }
  HttpOptions http = s.http;
  http.google_drive = m.google_drive;
  if (m.hub) http.bearer_token = s.hub_token;
  if (!http.log && s.log) http.log = s.log;
  say(s, spec == m.url ? fmt::format("fetching {} into {}", spec, dest)
                       : fmt::format("fetching {} from {} into {}", spec, m.url, dest));
  HttpResult got;
  try {
    got = http_download(m.url, partial, http);
  } catch (const Error& e) {
    fail("cannot fetch {}: {}; {}", spec, e.what(), by_hand(m, dest));
  }
  say(s, fmt::format("checking {} ({} bytes): layout, every tensor, SHA-256", partial, got.bytes));
  const WeightsVerdict v = validate_weights_file(partial, true, m.quant_bits);
  if (!v.ok) {
    // A page or another file: resuming it cannot help, so it goes.
    fs::remove(partial, ec);
    fail("cannot use {} from {}: the download is {}; nothing was kept under {} ({})", spec, got.final_url, v.verdict,
         dest, by_hand(m, dest));
  }
  StoreResult r;
  r.path = dest;
  r.bytes = got.bytes;
  r.sha256 = sha256_file(partial);
  r.fetched = true;
  // The old file's manifest goes first: a crash before the new one is written leaves a file
  // without manifest (validated and recorded at its next load), never a file beside the
  // wrong hash.
  fs::remove(dest + kManifestSuffix, ec);
  if (::rename(partial.c_str(), dest.c_str()) != 0)
    fail("cannot rename {} to {}: {}", partial, dest, std::strerror(errno));
  sync_dir(s.dir);
  write_manifest(dest, m, r.sha256, r.bytes, v, "fetched");
  say(s, fmt::format("{}: {}; sha256 {} recorded in {}{}", dest, v.verdict, r.sha256, m.file, kManifestSuffix));
  return r;
}

StoreResult ensure_model(const std::string& spec, const ModelStoreSettings& s) {
  const ModelSpec m = parse_model_spec(spec, s);
  const std::string dest = (fs::path(s.dir) / m.file).string();
  std::error_code ec;
  if (fs::is_regular_file(dest, ec)) return check_present(dest, m, s);
  if (s.offline) {
    const bool env_dir = env_or_null("TREEMESH_MODEL_DIR") != nullptr;
    fail("--model {}: {} not found in {} ({}) and $TREEMESH_OFFLINE is set: run `treemesh model fetch {}`, or "
         "{} (the reference's release: github.com/sail-sg/TreeMeshGPT{})",
         spec, m.file, env_dir ? "$TREEMESH_MODEL_DIR" : "the model folder", s.dir, spec, by_hand(m, dest),
         m.google_drive ? ", about 1.6 GiB" : "");
  }
  say(s, fmt::format("--model {}: {} is not in {}: fetching it (once)", spec, m.file, s.dir));
  return fetch_model(spec, s);
}

std::vector<StoredModel> list_models(const ModelStoreSettings& s, bool hash) {
  std::vector<StoredModel> out;
  std::error_code ec;
  if (!fs::is_directory(s.dir, ec)) return out;
  std::vector<fs::path> files;
  for (const auto& e : fs::directory_iterator(s.dir, ec))
    if (e.is_regular_file(ec)) files.push_back(e.path());
  std::sort(files.begin(), files.end());
  for (const fs::path& p : files) {
    const std::string name = p.filename().string();
    if (ends_with(name, kManifestSuffix) || name.find(".tmp-") != std::string::npos || name[0] == '.') continue;
    StoredModel m;
    m.name = name;
    m.path = p.string();
    m.bytes = size_of(m.path);
    if (ends_with(name, kPartialSuffix)) {
      m.partial = true;
      m.name = name.substr(0, name.size() - std::strlen(kPartialSuffix));
      m.status = "partial download: `treemesh model fetch` resumes it";
      out.push_back(m);
      continue;
    }
    int quant_bits = 0;
    for (const auto& pm : published_models())
      if (pm.file == name) quant_bits = pm.quant_bits;
    try {
      const Manifest man = read_manifest(m.path);
      m.has_manifest = man.present;
      if (man.present) {
        m.sha256 = man.j["sha256"].get<std::string>();
        m.source = man.j.value("source", std::string());
        m.url = man.j.value("url", std::string());
      }
      const WeightsVerdict v = validate_weights_file(m.path, false, quant_bits);
      m.ok = v.ok;
      m.status = v.ok ? v.format + ", " + v.model : v.verdict;
      if (v.ok && man.present && man.j["bytes"].get<int64_t>() != m.bytes) {
        m.ok = false;
        m.status = fmt::format("{} bytes, manifest says {}", m.bytes, man.j["bytes"].get<int64_t>());
      } else if (v.ok && man.present && hash) {
        const std::string sha = sha256_file(m.path);
        if (sha != m.sha256) {
          m.ok = false;
          m.status = "SHA-256 " + sha + " does not match the manifest";
        }
      }
      if (v.ok && !man.present) m.status += " (no manifest: recorded at first load)";
    } catch (const Error& e) {
      m.ok = false;
      m.status = e.what();
    }
    out.push_back(m);
  }
  return out;
}

}  // namespace treemesh
