#pragma once
// Downloading one large file over HTTP(S) with libcurl (optional: without it every download
// throws one line saying so). What a 1.6 GB download over a flaky link needs:
//   - https with the system's certificate checks and proxies from the environment
//     (libcurl's defaults, never turned off here); only http and https, redirects included.
//   - everything goes to one partial file (the model store's NAME.partial), resumed with
//     Range; a server that ignores Range (200, not 206) starts again from zero. Renaming the
//     finished file into place is the caller's (the model store validates it first), so the
//     final name never holds a partial file.
//   - connect and low-speed timeouts, retries with exponential back-off.
//   - progress on stderr: a bar with bytes/s and ETA on a terminal, a line every few
//     seconds otherwise.
//   - Google Drive's large-file flow: uc?export=download answers an HTML confirmation page
//     (the "virus scan" warning) whose download form / link / downloadUrl is followed, with
//     the session's cookies, to drive.usercontent.google.com (what gdown does).
// An HTML page where a file was expected is refused, never written under DEST.
#include <cstdint>
#include <functional>
#include <string>
#include <string_view>

namespace treemesh {

struct HttpOptions {
  long connect_timeout_s = 30;  // TCP + TLS handshake
  long low_speed_time_s = 60;   // give up when under low_speed_bytes/s for this long (stalls,
                                // and a server that accepts but never answers)
  long low_speed_bytes = 1;
  int retries = 4;              // further attempts after a transient failure
  double backoff_s = 2;         // first wait between attempts, doubled each time (max 60 s)
  bool google_drive = false;    // follow Drive's confirmation pages instead of refusing HTML
  std::string bearer_token;     // "Authorization: Bearer" for the first host only ($HF_TOKEN)
  bool progress = true;         // progress bar / lines on stderr
  double progress_every_s = 5;  // the line interval when stderr is not a terminal
  // One line of what is being done ("resuming at 812.3 MB"); default: "fetch: LINE" on stderr.
  std::function<void(const std::string&)> log;
};

struct HttpResult {
  int64_t bytes = 0;        // size of DEST.partial when done
  int64_t resumed_at = 0;   // bytes kept from an earlier attempt or run (0: from scratch)
  int attempts = 0;         // request chains tried (1 when the first one succeeded)
  std::string final_url;    // the address the file came from, after redirects and Drive pages
  std::string filename;     // from Content-Disposition, "" when none (informative only)
};

// True when built with libcurl. [O(1)]
bool http_available();
// "libcurl/7.88.1 OpenSSL/3.0.15 ..." or "built without libcurl". [O(1)]
std::string http_client_version();

// Downloads `url` into `partial` (resuming what it holds), retrying transient failures.
// Leaves `partial` complete on success; on failure it stays for a later resume (a disk-full
// or unwritable folder included: only the caller renames). Throws Error with one line: what
// failed, the address, the attempts. [O(size)]
HttpResult http_download(const std::string& url, const std::string& partial, const HttpOptions& opt);

// The next address of a Google Drive confirmation page served from `page_url`: the
// #download-form's action with its hidden inputs (id, export, confirm, uuid), an
// href="/uc?export=download..." link (resolved against page_url's origin), or a
// "downloadUrl" JSON string. Throws Error with the page's uc-error-subcaption (quota
// exceeded, ...) or saying no link was found. [O(page)]
std::string drive_confirmation_url(std::string_view page, const std::string& page_url);

// Whether `head` (a file's or body's first bytes) is an HTML page (a doctype, <html> or
// <head> near the start, after spaces and a UTF-8 BOM). [O(head)]
bool looks_like_html(std::string_view head);
// What an HTML page says, for an error line: its uc-error-subcaption, else its <title>,
// entities and tags removed, at most 200 characters; "" when it has neither. [O(page)]
std::string html_page_summary(std::string_view page);

// The text of `s` with "%XX" escapes for everything but unreserved characters, for a query
// value. [O(n)]
std::string url_escape(std::string_view s);
// "%41" -> "A"; with plus_is_space also "+" -> " " (a query value as forms encode it). [O(n)]
std::string url_unescape(std::string_view s, bool plus_is_space = true);

}  // namespace treemesh
