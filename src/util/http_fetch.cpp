// HTTP(S) downloads with libcurl (see http_fetch.hpp). The page helpers (Drive's confirmation
// page, HTML sniffing) need no libcurl and are always built; http_download without libcurl
// throws one line saying so.
#include "treemesh/util/http_fetch.hpp"

#include <fcntl.h>
#include <sys/file.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <memory>
#include <mutex>
#include <thread>
#include <utility>
#include <vector>

#include "treemesh/error.hpp"
#include "treemesh/version.hpp"

#ifdef TREEMESH_HAVE_CURL
#include <curl/curl.h>
#endif

namespace treemesh {
namespace {

// ASCII lower case (pages are searched case-insensitively). [O(n)]
std::string lower(std::string_view s) {
  std::string r(s);
  for (char& c : r)
    if (c >= 'A' && c <= 'Z') c = char(c - 'A' + 'a');
  return r;
}

// The few entities Drive's pages use in attribute values and captions, and numeric ones. [O(n)]
std::string html_unescape(std::string_view s) {
  static const std::pair<std::string_view, std::string_view> named[] = {
      {"&amp;", "&"}, {"&lt;", "<"}, {"&gt;", ">"}, {"&quot;", "\""}, {"&apos;", "'"}, {"&nbsp;", " "}};
  std::string r;
  for (size_t i = 0; i < s.size();) {
    if (s[i] != '&') {
      r += s[i++];
      continue;
    }
    bool done = false;
    for (auto [k, v] : named)
      if (s.substr(i, k.size()) == k) {
        r += v;
        i += k.size();
        done = true;
        break;
      }
    if (done) continue;
    size_t semi = s.find(';', i);
    if (s.substr(i, 2) == "&#" && semi != std::string_view::npos && semi - i <= 8) {
      const bool hex = i + 2 < s.size() && (s[i + 2] == 'x' || s[i + 2] == 'X');
      std::string digits(s.substr(i + (hex ? 3 : 2), semi - i - (hex ? 3 : 2)));
      char* end = nullptr;
      const long code = std::strtol(digits.c_str(), &end, hex ? 16 : 10);
      if (!digits.empty() && end && *end == 0 && code > 0 && code < 128) {
        r += char(code);
        i = semi + 1;
        continue;
      }
    }
    r += s[i++];
  }
  return r;
}

// Tags removed, white space collapsed, entities decoded, at most `max` characters. [O(n)]
std::string plain_text(std::string_view html, size_t max) {
  std::string text;
  bool in_tag = false;
  for (char c : html) {
    if (c == '<') in_tag = true;
    if (!in_tag) text += (c == '\n' || c == '\r' || c == '\t') ? ' ' : c;
    if (c == '>') in_tag = false;
  }
  text = html_unescape(text);
  std::string r;
  for (char c : text)
    if (c != ' ' || (!r.empty() && r.back() != ' ')) r += c;
  while (!r.empty() && r.back() == ' ') r.pop_back();
  if (r.size() > max) r = r.substr(0, max - 3) + "...";
  return r;
}

// The attributes of one tag's text ("<form id=a action='b'>"): lower-case names, decoded
// values. [O(tag)]
std::vector<std::pair<std::string, std::string>> tag_attributes(std::string_view tag) {
  std::vector<std::pair<std::string, std::string>> out;
  size_t i = tag.find_first_of(" \t\r\n");  // after the tag name
  while (i != std::string_view::npos && i < tag.size()) {
    while (i < tag.size() && (std::isspace(static_cast<unsigned char>(tag[i])) || tag[i] == '/')) ++i;
    size_t name_end = i;
    while (name_end < tag.size() && tag[name_end] != '=' && tag[name_end] != '>' &&
           !std::isspace(static_cast<unsigned char>(tag[name_end])))
      ++name_end;
    if (name_end == i) break;
    std::string name = lower(tag.substr(i, name_end - i));
    i = name_end;
    std::string value;
    if (i < tag.size() && tag[i] == '=') {
      ++i;
      if (i < tag.size() && (tag[i] == '"' || tag[i] == '\'')) {
        const char q = tag[i++];
        size_t e = tag.find(q, i);
        if (e == std::string_view::npos) e = tag.size();
        value = tag.substr(i, e - i);
        i = e + 1;
      } else {
        size_t e = i;
        while (e < tag.size() && tag[e] != '>' && !std::isspace(static_cast<unsigned char>(tag[e]))) ++e;
        value = tag.substr(i, e - i);
        i = e;
      }
    }
    out.emplace_back(std::move(name), html_unescape(value));
  }
  return out;
}

std::string attribute(const std::vector<std::pair<std::string, std::string>>& attrs, const std::string& name) {
  for (const auto& [k, v] : attrs)
    if (k == name) return v;
  return "";
}

// scheme://host[:port] of an absolute address, "" when it has none. [O(n)]
std::string origin_of(const std::string& url) {
  const size_t p = url.find("://");
  if (p == std::string::npos) return "";
  const size_t e = url.find_first_of("/?#", p + 3);
  return url.substr(0, e);
}

// `ref` made absolute against the page it came from (only absolute and root-relative
// references occur on Drive's pages). [O(n)]
std::string resolve_reference(const std::string& ref, const std::string& page_url) {
  if (ref.find("://") != std::string::npos) return ref;
  if (!ref.empty() && ref[0] == '/') return origin_of(page_url) + ref;
  const size_t slash = page_url.rfind('/');
  return (slash == std::string::npos ? page_url : page_url.substr(0, slash + 1)) + ref;
}

}  // namespace

std::string url_unescape(std::string_view s, bool plus_is_space) {
  std::string r;
  for (size_t i = 0; i < s.size(); ++i) {
    if (plus_is_space && s[i] == '+') {
      r += ' ';
    } else if (s[i] == '%' && i + 2 < s.size() && std::isxdigit(static_cast<unsigned char>(s[i + 1])) &&
               std::isxdigit(static_cast<unsigned char>(s[i + 2]))) {
      r += char(std::stoi(std::string(s.substr(i + 1, 2)), nullptr, 16));
      i += 2;
    } else {
      r += s[i];
    }
  }
  return r;
}

std::string url_escape(std::string_view s) {
  static const char* hex = "0123456789ABCDEF";
  std::string r;
  for (unsigned char c : s) {
    if (std::isalnum(c) || c == '-' || c == '_' || c == '.' || c == '~') {
      r += char(c);
    } else {
      r += '%';
      r += hex[c >> 4];
      r += hex[c & 15];
    }
  }
  return r;
}

bool looks_like_html(std::string_view head) {
  size_t i = 0;
  if (head.substr(0, 3) == "\xEF\xBB\xBF") i = 3;
  while (i < head.size() && std::isspace(static_cast<unsigned char>(head[i]))) ++i;
  if (i >= head.size() || head[i] != '<') return false;
  const std::string l = lower(head.substr(i, 1024));
  for (const char* mark : {"<!doctype html", "<html", "<head", "<body", "<meta", "<title"})
    if (l.find(mark) != std::string::npos) return true;
  return false;
}

std::string html_page_summary(std::string_view page) {
  const std::string l = lower(page);
  // Drive's error pages: <p class="uc-error-subcaption">Too many users have viewed ...</p>
  if (size_t p = l.find("uc-error-subcaption"); p != std::string::npos) {
    const size_t b = l.find('>', p), e = l.find("</p>", p);
    if (b != std::string::npos && e != std::string::npos && b < e) {
      std::string t = plain_text(page.substr(b + 1, e - b - 1), 200);
      if (!t.empty()) return t;
    }
  }
  if (size_t p = l.find("<title"); p != std::string::npos) {
    const size_t b = l.find('>', p), e = l.find("</title>", p);
    if (b != std::string::npos && e != std::string::npos && b < e) return plain_text(page.substr(b + 1, e - b - 1), 200);
  }
  return "";
}

std::string drive_confirmation_url(std::string_view page, const std::string& page_url) {
  const std::string l = lower(page);
  // 1. Today's page: <form id="download-form" action="https://drive.usercontent.google.com/download">
  //    with hidden id, export, confirm and uuid inputs; the address is the action with those
  //    added to (or replacing) its query, as the browser would submit it.
  if (size_t p = l.find("download-form"); p != std::string::npos) {
    const size_t open = l.rfind('<', p), close = l.find('>', p);
    if (open != std::string::npos && close != std::string::npos && l.compare(open, 5, "<form") == 0) {
      const auto attrs = tag_attributes(page.substr(open, close - open));
      if (attribute(attrs, "id") == "download-form" && !attribute(attrs, "action").empty()) {
        std::string action = resolve_reference(attribute(attrs, "action"), page_url);
        std::vector<std::pair<std::string, std::string>> query;
        if (size_t q = action.find('?'); q != std::string::npos) {
          std::string_view qs = std::string_view(action).substr(q + 1);
          while (!qs.empty()) {
            const size_t amp = qs.find('&');
            std::string_view kv = qs.substr(0, amp);
            const size_t eq = kv.find('=');
            if (!kv.empty())
              query.emplace_back(url_unescape(kv.substr(0, eq)),
                                 eq == std::string_view::npos ? "" : url_unescape(kv.substr(eq + 1)));
            qs = amp == std::string_view::npos ? std::string_view() : qs.substr(amp + 1);
          }
          action.resize(q);
        }
        const size_t end = l.find("</form", close);
        for (size_t i = l.find("<input", close); i != std::string::npos && i < end; i = l.find("<input", i + 6)) {
          const size_t ie = l.find('>', i);
          if (ie == std::string::npos) break;
          const auto in = tag_attributes(page.substr(i, ie - i));
          if (lower(attribute(in, "type")) != "hidden" || attribute(in, "name").empty()) continue;
          const std::string name = attribute(in, "name"), value = attribute(in, "value");
          auto it = std::find_if(query.begin(), query.end(), [&](auto& kv) { return kv.first == name; });
          if (it != query.end())
            it->second = value;
          else
            query.emplace_back(name, value);
        }
        std::string url = action;
        for (size_t i = 0; i < query.size(); ++i)
          url += (i ? "&" : "?") + url_escape(query[i].first) + "=" + url_escape(query[i].second);
        return url;
      }
    }
  }
  // 2. The older page: <a href="/uc?export=download&amp;confirm=XXXX&amp;id=ID">
  if (size_t p = page.find("href=\"/uc?export=download"); p != std::string::npos) {
    const size_t b = p + 6, e = page.find('"', b);
    if (e != std::string::npos) return resolve_reference(html_unescape(page.substr(b, e - b)), page_url);
  }
  // 3. A page script's "downloadUrl":"https://...\u003d...\u0026..."
  if (size_t p = page.find("\"downloadUrl\":\""); p != std::string::npos) {
    const size_t b = p + 15, e = page.find('"', b);
    if (e != std::string::npos) {
      std::string u(page.substr(b, e - b));
      for (auto [k, v] : {std::pair<std::string_view, std::string_view>{"\\u003d", "="}, {"\\u0026", "&"}, {"\\/", "/"}}) {
        for (size_t i = u.find(k); i != std::string::npos; i = u.find(k, i + v.size())) u.replace(i, k.size(), v);
      }
      return u;
    }
  }
  if (l.find("uc-error-subcaption") != std::string::npos)
    fail("Google Drive refused the download: {}", html_page_summary(page));
  const std::string title = html_page_summary(page);
  fail("Google Drive sent a page without a download link{} (the file may not be shared with 'Anyone with the "
       "link', or too many people downloaded it today)",
       title.empty() ? "" : " ('" + title + "')");
}

#ifndef TREEMESH_HAVE_CURL

bool http_available() { return false; }
std::string http_client_version() { return "built without libcurl"; }
HttpResult http_download(const std::string& url, const std::string&, const HttpOptions&) {
  fail("cannot download {}: this treemesh was built without libcurl (Debian: libcurl4-openssl-dev, then "
       "configure again)",
       url);
}

#else

namespace {

// A failure worth another attempt: the network, a timeout, a cut-off transfer, HTTP 5xx.
class Transient : public Error {
 public:
  using Error::Error;
};

void curl_init_once() {
  static std::once_flag once;
  std::call_once(once, [] { curl_global_init(CURL_GLOBAL_DEFAULT); });
}

// "812.3 MB" (decimal units, as inspect-model prints sizes). [O(1)]
std::string human_bytes(double b) {
  if (b < 1e3) return fmt::format("{:.0f} B", b);
  if (b < 1e6) return fmt::format("{:.1f} kB", b / 1e3);
  if (b < 1e9) return fmt::format("{:.1f} MB", b / 1e6);
  return fmt::format("{:.2f} GB", b / 1e9);
}

std::string human_seconds(double s) {
  if (!std::isfinite(s) || s < 0) return "?";
  if (s < 60) return fmt::format("{:.0f}s", s);
  if (s < 3600) return fmt::format("{}m{:02d}s", int(s / 60), int(s) % 60);
  return fmt::format("{}h{:02d}m", int(s / 3600), int(s / 60) % 60);
}

// Download progress of one response: a bar redrawn in place (5 per second) on a terminal, a
// line every `every` seconds otherwise. The rate counts this response's bytes only (a resumed
// part is not "speed"); the bar and ETA count the whole file.
class ByteProgress {
 public:
  ByteProgress(std::string label, bool enabled, double every, int64_t start, int64_t total)
      : label_(std::move(label)), enabled_(enabled), tty_(isatty(2)), every_(every), start_(start), total_(total),
        t0_(std::chrono::steady_clock::now()), last_(t0_) {}
  ~ByteProgress() { finish(); }
  // [O(1)], draws when due
  void update(int64_t done) {
    done_ = done;
    if (!enabled_ || finished_) return;
    const auto now = std::chrono::steady_clock::now();
    if (std::chrono::duration<double>(now - last_).count() < (tty_ ? 0.2 : every_)) return;
    last_ = now;
    draw(false);
  }
  void finish() {
    if (!enabled_ || finished_) return;
    finished_ = true;
    draw(true);
  }

 private:
  void draw(bool final) {
    const double t = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0_).count();
    const double rate = t > 0 ? double(done_ - start_) / t : 0;
    std::string line = label_;
    if (total_ > 0) {
      const double frac = std::clamp(double(done_) / double(total_), 0.0, 1.0);
      const int width = 30, filled = int(frac * width);
      line += fmt::format(" [{}{}] {} / {}", std::string(filled, '#'), std::string(width - filled, '.'),
                          human_bytes(double(done_)), human_bytes(double(total_)));
    } else {
      line += " " + human_bytes(double(done_));
    }
    line += fmt::format("  {}/s", human_bytes(rate));
    if (final)
      line += fmt::format("  in {}", human_seconds(t));
    else if (total_ > 0 && rate > 0)
      line += fmt::format("  ETA {}", human_seconds(double(total_ - done_) / rate));
    if (tty_)
      std::fprintf(stderr, "\r%s\033[K%s", line.c_str(), final ? "\n" : "");
    else
      std::fprintf(stderr, "%s\n", line.c_str());
    std::fflush(stderr);
  }
  std::string label_;
  bool enabled_, tty_, finished_ = false;
  double every_;
  int64_t start_, total_, done_ = 0;
  std::chrono::steady_clock::time_point t0_, last_;
};

enum class Body { Undecided, File, Page, ErrorBody };

// One request's state, shared with libcurl's callbacks. The headers are those of the last
// response of the redirect chain (each "HTTP/" status line starts them afresh).
struct Transfer {
  const HttpOptions* opt = nullptr;
  std::string label;
  int fd = -1;
  int64_t offset = 0;  // bytes kept in the partial file, asked for with Range when > 0
  long status = 0;
  std::string content_type, content_range, disposition;
  int64_t content_length = -1;
  Body body = Body::Undecided;
  std::string buffer;       // a page's or an error's body (capped)
  int64_t written = 0;      // file bytes written from this response
  int write_errno = 0;      // set when writing the file failed (the transfer is stopped)
  std::string stop_reason;  // set when the callbacks stopped the transfer on purpose
  bool restarted = false;   // a 200 answered our Range: the file was truncated
  std::unique_ptr<ByteProgress> progress;
};

void log_line(const HttpOptions& opt, const std::string& line) {
  if (opt.log) {
    opt.log(line);
  } else {
    std::fprintf(stderr, "fetch: %s\n", line.c_str());
    std::fflush(stderr);
  }
}

int64_t file_size(int fd) {
  struct stat st {};
  return ::fstat(fd, &st) == 0 ? int64_t(st.st_size) : 0;
}

// Empties the partial file (not a device: /dev/full stands for a full disk in the tests). [O(1)]
void truncate_file(int fd) {
  if (file_size(fd) > 0 && ::ftruncate(fd, 0) != 0) fail("cannot truncate the partial file: {}", std::strerror(errno));
  ::lseek(fd, 0, SEEK_SET);
}

// "bytes 100-199/1000" -> {100, 1000}; "bytes */1000" -> {-1, 1000}; {-1, -1} when unparsable. [O(1)]
std::pair<int64_t, int64_t> parse_content_range(const std::string& v) {
  const std::string l = lower(v);
  if (l.rfind("bytes ", 0) != 0) return {-1, -1};
  const size_t slash = l.find('/');
  int64_t start = -1, total = -1;
  if (slash == std::string::npos) return {-1, -1};
  if (l[6] != '*') start = std::strtoll(l.c_str() + 6, nullptr, 10);
  if (l[slash + 1] != '*') total = std::strtoll(l.c_str() + slash + 1, nullptr, 10);
  return {start, total};
}

// `filename="x.pt"` or filename*=UTF-8''x.pt of a Content-Disposition, path separators
// replaced (as gdown sanitizes it). [O(n)]
std::string disposition_filename(const std::string& v) {
  std::string name;
  if (size_t p = v.find("filename*=UTF-8''"); p != std::string::npos) {
    name = url_unescape(v.substr(p + 17, v.find(';', p) - p - 17));
  } else if (size_t q = v.find("filename=\""); q != std::string::npos) {
    const size_t e = v.find('"', q + 10);
    name = v.substr(q + 10, e == std::string::npos ? std::string::npos : e - q - 10);
  }
  for (char& c : name)
    if (c == '/' || c == '\\' || c == 0) c = '_';
  return name;
}

size_t on_header(char* data, size_t size, size_t n, void* user) {
  auto& t = *static_cast<Transfer*>(user);
  std::string line(data, size * n);
  while (!line.empty() && (line.back() == '\n' || line.back() == '\r')) line.pop_back();
  if (line.rfind("HTTP/", 0) == 0) {  // a new response (after a redirect): forget the last one's
    const size_t sp = line.find(' ');
    t.status = sp == std::string::npos ? 0 : std::strtol(line.c_str() + sp + 1, nullptr, 10);
    t.content_type.clear();
    t.content_range.clear();
    t.disposition.clear();
    t.content_length = -1;
    return size * n;
  }
  const size_t colon = line.find(':');
  if (colon == std::string::npos) return size * n;
  const std::string name = lower(line.substr(0, colon));
  size_t b = colon + 1;
  while (b < line.size() && line[b] == ' ') ++b;
  const std::string value = line.substr(b);
  if (name == "content-type") t.content_type = lower(value);
  if (name == "content-range") t.content_range = value;
  if (name == "content-disposition") t.disposition = value;
  if (name == "content-length") t.content_length = std::strtoll(value.c_str(), nullptr, 10);
  return size * n;
}

// What this response's body is, seen at its first bytes (`head`, maybe empty): an error, a
// page (HTML by type, or by its first bytes when it starts the file), or the file, whose
// bytes go to the partial file at the right place. False stops the transfer. [O(head)]
bool decide_body(Transfer& t, std::string_view head) {
  if (t.status >= 400 || (t.status != 200 && t.status != 206)) {
    t.body = Body::ErrorBody;
    return true;
  }
  if (t.content_type.rfind("text/html", 0) == 0 || (t.status == 200 && looks_like_html(head))) {
    t.body = Body::Page;
    return true;
  }
  if (t.status == 206) {
    const auto [start, total] = parse_content_range(t.content_range);
    if (t.offset == 0 || start != t.offset) {
      t.stop_reason = fmt::format("the server sent bytes from {} ('Content-Range: {}') when asked for {}-", start,
                                  t.content_range, t.offset);
      return false;
    }
    ::lseek(t.fd, t.offset, SEEK_SET);
  } else {  // 200: the whole file, whatever Range asked for
    if (t.offset > 0) {
      log_line(*t.opt, fmt::format("the server ignored Range (HTTP 200, not 206): starting again from zero, "
                                   "{} kept bytes dropped",
                                   t.offset));
      t.restarted = true;
    }
    truncate_file(t.fd);
    t.offset = 0;
  }
  t.body = Body::File;
  const int64_t total = t.content_length >= 0 ? t.offset + t.content_length : -1;
  t.progress = std::make_unique<ByteProgress>(t.label, t.opt->progress, t.opt->progress_every_s, t.offset, total);
  return true;
}

size_t on_body(char* data, size_t size, size_t n, void* user) {
  auto& t = *static_cast<Transfer*>(user);
  const size_t bytes = size * n;
  if (t.body == Body::Undecided && !decide_body(t, std::string_view(data, bytes))) return 0;
  if (t.body == Body::File) {
    for (size_t done = 0; done < bytes;) {
      const ssize_t w = ::write(t.fd, data + done, bytes - done);
      if (w < 0 && errno == EINTR) continue;
      if (w <= 0) {
        t.write_errno = w < 0 ? errno : ENOSPC;
        return 0;
      }
      done += size_t(w);
    }
    t.written += int64_t(bytes);
    t.progress->update(t.offset + t.written);
    return bytes;
  }
  const size_t cap = t.body == Body::Page ? (4u << 20) : (64u << 10);
  if (t.buffer.size() + bytes > cap) {
    if (t.body == Body::Page) {
      t.stop_reason = "an HTML page of more than 4 MiB";
      return 0;
    }
    t.buffer.append(data, cap - t.buffer.size());
    return bytes;
  }
  t.buffer.append(data, bytes);
  return bytes;
}

int on_progress(void* user, curl_off_t, curl_off_t, curl_off_t, curl_off_t) {
  auto& t = *static_cast<Transfer*>(user);
  if (t.progress) t.progress->update(t.offset + t.written);  // redraws a stalled transfer too
  return 0;
}

struct CurlDeleter {
  void operator()(CURL* h) const { curl_easy_cleanup(h); }
};
struct FdCloser {
  int fd;
  ~FdCloser() {
    if (fd >= 0) ::close(fd);
  }
};

// The handle's fixed settings. Certificate checks and proxies are libcurl's defaults
// (CA bundle of the system, $https_proxy / $no_proxy): never touched here. [O(1)]
void configure(CURL* h, const HttpOptions& opt) {
  curl_easy_setopt(h, CURLOPT_FOLLOWLOCATION, 1L);
  curl_easy_setopt(h, CURLOPT_MAXREDIRS, 10L);
#if LIBCURL_VERSION_NUM >= 0x075500
  curl_easy_setopt(h, CURLOPT_PROTOCOLS_STR, "http,https");
  curl_easy_setopt(h, CURLOPT_REDIR_PROTOCOLS_STR, "http,https");
#else
  curl_easy_setopt(h, CURLOPT_PROTOCOLS, long(CURLPROTO_HTTP | CURLPROTO_HTTPS));
  curl_easy_setopt(h, CURLOPT_REDIR_PROTOCOLS, long(CURLPROTO_HTTP | CURLPROTO_HTTPS));
#endif
  curl_easy_setopt(h, CURLOPT_CONNECTTIMEOUT, opt.connect_timeout_s);
  curl_easy_setopt(h, CURLOPT_LOW_SPEED_LIMIT, opt.low_speed_bytes);
  curl_easy_setopt(h, CURLOPT_LOW_SPEED_TIME, opt.low_speed_time_s);
  curl_easy_setopt(h, CURLOPT_NOSIGNAL, 1L);
  curl_easy_setopt(h, CURLOPT_TCP_KEEPALIVE, 1L);
  // Drive's confirmation form is answered with the cookies its page set: the cookie engine
  // of this handle, in memory, for the one download.
  curl_easy_setopt(h, CURLOPT_COOKIEFILE, "");
  const std::string agent = fmt::format("treemesh/{} libcurl/{}", kVersion, LIBCURL_VERSION);
  curl_easy_setopt(h, CURLOPT_USERAGENT, agent.c_str());  // libcurl copies strings
  curl_easy_setopt(h, CURLOPT_HEADERFUNCTION, on_header);
  curl_easy_setopt(h, CURLOPT_WRITEFUNCTION, on_body);
  curl_easy_setopt(h, CURLOPT_XFERINFOFUNCTION, on_progress);
  curl_easy_setopt(h, CURLOPT_NOPROGRESS, 0L);
}

// What a failed request means for the next attempt: a network failure or timeout is
// transient, a bad address or certificate is not. [O(1)]
[[noreturn]] void fail_request(CURLcode rc, const char* errbuf, const HttpOptions& opt) {
  std::string what = errbuf[0] ? errbuf : curl_easy_strerror(rc);
  while (!what.empty() && (what.back() == '\n' || what.back() == ' ')) what.pop_back();
  switch (rc) {
    case CURLE_OPERATION_TIMEDOUT:
      throw Transient(fmt::format("timed out ({}: connect limit {} s, or under {} B/s for {} s)", what,
                                  opt.connect_timeout_s, opt.low_speed_bytes, opt.low_speed_time_s));
    case CURLE_COULDNT_CONNECT:
    case CURLE_PARTIAL_FILE:
    case CURLE_RECV_ERROR:
    case CURLE_SEND_ERROR:
    case CURLE_GOT_NOTHING:
    case CURLE_SSL_CONNECT_ERROR:
    case CURLE_HTTP2:
    case CURLE_HTTP2_STREAM:
    case CURLE_COULDNT_RESOLVE_PROXY:
      throw Transient(what);
    case CURLE_COULDNT_RESOLVE_HOST:
      fail("{} (offline, or no DNS)", what);
    case CURLE_PEER_FAILED_VERIFICATION:
      fail("{} (the server's certificate did not verify; a proxy that intercepts https needs its CA in the "
           "system store)",
           what);
    default:
      fail("{}", what);
  }
}

// One attempt: requests from `url`, following Drive's confirmation pages, until the file's
// body has been written to the partial file (or it was complete already). [O(size)]
void attempt(CURL* h, const std::string& url, int fd, const HttpOptions& opt, const std::string& label,
             const std::string& partial, HttpResult& res) {
  std::string cur = url;
  bool no_range = false;
  for (int hop = 0; hop < 6; ++hop) {
    Transfer t;
    t.opt = &opt;
    t.label = label;
    t.fd = fd;
    t.offset = no_range ? 0 : file_size(fd);
    char errbuf[CURL_ERROR_SIZE] = {0};
    curl_easy_setopt(h, CURLOPT_ERRORBUFFER, errbuf);
    curl_easy_setopt(h, CURLOPT_URL, cur.c_str());
    const std::string range = fmt::format("{}-", t.offset);
    curl_easy_setopt(h, CURLOPT_RANGE, t.offset > 0 ? range.c_str() : nullptr);
    curl_easy_setopt(h, CURLOPT_HEADERDATA, &t);
    curl_easy_setopt(h, CURLOPT_WRITEDATA, &t);
    curl_easy_setopt(h, CURLOPT_XFERINFODATA, &t);
    const CURLcode rc = curl_easy_perform(h);
    if (t.progress) t.progress->finish();
    if (rc == CURLE_OK && t.body == Body::Undecided) decide_body(t, {});  // an empty body
    char* eff = nullptr;
    curl_easy_getinfo(h, CURLINFO_EFFECTIVE_URL, &eff);
    const std::string effective = eff ? eff : cur;
    if (t.write_errno) fail("cannot write {}: {}", partial, std::strerror(t.write_errno));
    if (!t.stop_reason.empty()) {
      if (t.body == Body::Undecided) {  // a Range answer for other bytes: start again
        truncate_file(fd);
        throw Transient(t.stop_reason + "; starting again from zero");
      }
      fail("{}", t.stop_reason);
    }
    if (rc != CURLE_OK) fail_request(rc, errbuf, opt);
    if (t.body == Body::File) {
      if (t.content_length >= 0 && t.written != t.content_length)
        throw Transient(fmt::format("cut off after {} of {} bytes", t.written, t.content_length));
      res.final_url = effective;
      res.filename = disposition_filename(t.disposition);
      return;
    }
    if (t.body == Body::Page) {
      if (t.status == 206) {  // a page that honoured our Range: ask again for all of it
        no_range = true;
        continue;
      }
      if (!opt.google_drive) {
        const std::string what = html_page_summary(t.buffer);
        fail("the server sent an HTML page, not the file{}", what.empty() ? "" : " ('" + what + "')");
      }
      cur = drive_confirmation_url(t.buffer, effective);
      no_range = false;
      log_line(opt, "Google Drive asks to confirm the download of a large file (its virus-scan page): following "
                    "its download form");
      continue;
    }
    // an HTTP error
    if (t.status == 416) {  // nothing after our offset: complete already, or a stale partial
      const auto [start, total] = parse_content_range(t.content_range);
      if (total >= 0 && total == t.offset) {
        res.final_url = effective;
        return;
      }
      truncate_file(fd);
      throw Transient(fmt::format("the server cannot resume at byte {} (HTTP 416); starting again from zero", t.offset));
    }
    const std::string page = html_page_summary(t.buffer);
    const std::string what =
        fmt::format("HTTP {}{}", t.status, page.empty() ? "" : " ('" + page + "')");
    if (t.status == 408 || t.status == 429 || t.status >= 500) throw Transient(what);
    if (t.status == 401 || t.status == 403)
      fail("{}: the server wants permission (a private or gated file; on the hub, set $HF_TOKEN)", what);
    fail("{}", what);
  }
  fail("more than 5 confirmation pages in a row");
}

// A failed download that got no byte leaves no empty NAME.partial behind (only a regular
// file: a partial that is a link or device stays as it was). [O(1)]
void drop_if_empty(int fd, const std::string& partial) {
  struct stat st {};
  if (::fstat(fd, &st) == 0 && S_ISREG(st.st_mode) && st.st_size == 0) ::unlink(partial.c_str());
}

}  // namespace

bool http_available() { return true; }

std::string http_client_version() { return curl_version(); }

HttpResult http_download(const std::string& url, const std::string& partial, const HttpOptions& opt) {
  curl_init_once();
  // The partial file stays open (and locked) for the whole download: a second treemesh
  // fetching the same file waits for nothing and is told so.
  FdCloser fd{::open(partial.c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0644)};
  if (fd.fd < 0) fail("cannot write {}: {}", partial, std::strerror(errno));
  if (::flock(fd.fd, LOCK_EX | LOCK_NB) != 0)
    fail("{}: another treemesh is downloading into it (wait for it, or end it)", partial);
  std::unique_ptr<CURL, CurlDeleter> h(curl_easy_init());
  if (!h) fail("GET {}: libcurl could not start", url);
  configure(h.get(), opt);
  if (!opt.bearer_token.empty()) {  // libcurl sends it to this host only, never after a redirect elsewhere
    curl_easy_setopt(h.get(), CURLOPT_HTTPAUTH, long(CURLAUTH_BEARER));
    curl_easy_setopt(h.get(), CURLOPT_XOAUTH2_BEARER, opt.bearer_token.c_str());
  }
  std::string label = partial;
  if (size_t s = label.rfind('/'); s != std::string::npos) label = label.substr(s + 1);
  if (label.size() > 8 && label.compare(label.size() - 8, 8, ".partial") == 0) label.resize(label.size() - 8);
  HttpResult res;
  res.resumed_at = file_size(fd.fd);
  if (res.resumed_at > 0)
    log_line(opt, fmt::format("resuming {} at {} (HTTP Range)", partial, human_bytes(double(res.resumed_at))));
  const int attempts = 1 + std::max(0, opt.retries);
  for (int a = 1;; ++a) {
    try {
      res.attempts = a;
      attempt(h.get(), url, fd.fd, opt, label, partial, res);
      break;
    } catch (const Transient& e) {
      if (a >= attempts) {
        drop_if_empty(fd.fd, partial);
        fail("GET {}: {} ({} attempt{})", url, e.what(), attempts, attempts == 1 ? "" : "s");
      }
      const double wait = std::min(60.0, opt.backoff_s * std::pow(2.0, a - 1));
      log_line(opt, fmt::format("attempt {} of {} failed: {}; trying again in {:.1f} s (keeping {})", a, attempts,
                                e.what(), wait, human_bytes(double(file_size(fd.fd)))));
      std::this_thread::sleep_for(std::chrono::duration<double>(wait));
    } catch (const Error& e) {
      drop_if_empty(fd.fd, partial);
      fail("GET {}: {}", url, e.what());
    }
  }
  if (::fsync(fd.fd) != 0 && errno != EINVAL) fail("cannot write {}: {}", partial, std::strerror(errno));
  res.bytes = file_size(fd.fd);
  return res;
}

#endif  // TREEMESH_HAVE_CURL

}  // namespace treemesh
