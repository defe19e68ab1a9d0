// The model store and its HTTP client (ckpt/model_store.hpp, util/http_fetch.hpp) against a
// loopback server of this file's own (POSIX sockets on 127.0.0.1, an ephemeral port), which
// serves the reference-format fixture tests/fixtures/model/tiny_reference.pt directly, through
// an imitation of Google Drive's large-file confirmation flow and of the hub's redirect, cut
// off half-way, ignoring Range, as an HTML page, or not at all. No test reaches the internet.
#include <netinet/in.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <poll.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <functional>
#include <map>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "ckpt_test_util.hpp"
#include "test_util.hpp"
#include "treemesh/ckpt/model_store.hpp"
#include "treemesh/error.hpp"
#include "treemesh/util/http_fetch.hpp"
#include "treemesh/ckpt/model_lookup.hpp"
#include "treemesh/util/install_paths.hpp"
#include "treemesh/util/sha256.hpp"

namespace fs = std::filesystem;
using namespace treemesh;

namespace {

struct Request {
  std::string target, path, query;
  std::map<std::string, std::string> headers;  // lower-case names
  std::string header(const std::string& name) const {
    auto it = headers.find(name);
    return it == headers.end() ? "" : it->second;
  }
};

// Sends every byte, or gives up quietly when the client has gone (a test that cuts off).
void send_all(int fd, std::string_view bytes) {
  while (!bytes.empty()) {
    const ssize_t w = ::send(fd, bytes.data(), bytes.size(), MSG_NOSIGNAL);
    if (w <= 0) return;
    bytes.remove_prefix(size_t(w));
  }
}

void respond(int fd, int status, const std::string& reason, const std::vector<std::string>& headers,
             std::string_view body, std::optional<size_t> cut_at = std::nullopt) {
  std::string head = "HTTP/1.1 " + std::to_string(status) + " " + reason + "\r\n";
  for (const auto& h : headers) head += h + "\r\n";
  head += "Content-Length: " + std::to_string(body.size()) + "\r\nConnection: close\r\n\r\n";
  send_all(fd, head);
  send_all(fd, cut_at ? body.substr(0, *cut_at) : body);
}

// A file answered as a server that honours Range does: 206 from the asked offset, 416 past
// the end; `cut_at` stops the body after that many bytes (the length promised in full).
void serve_file(int fd, const Request& r, const std::string& bytes, std::vector<std::string> headers = {},
                bool honour_range = true, std::optional<size_t> cut_at = std::nullopt) {
  headers.push_back("Content-Type: application/octet-stream");
  const std::string range = r.header("range");
  if (honour_range && range.rfind("bytes=", 0) == 0) {
    const size_t from = std::stoull(range.substr(6));
    if (from >= bytes.size()) {
      headers.push_back("Content-Range: bytes */" + std::to_string(bytes.size()));
      respond(fd, 416, "Range Not Satisfiable", headers, "");
      return;
    }
    headers.push_back("Content-Range: bytes " + std::to_string(from) + "-" + std::to_string(bytes.size() - 1) + "/" +
                      std::to_string(bytes.size()));
    respond(fd, 206, "Partial Content", headers, std::string_view(bytes).substr(from), cut_at);
    return;
  }
  respond(fd, 200, "OK", headers, bytes, cut_at);
}

// One thread accepting on 127.0.0.1:0, one more per connection; each request goes to the
// handler (which writes the whole response), then the connection closes.
class LoopbackServer {
 public:
  using Handler = std::function<void(const Request&, int fd, const std::atomic<bool>& stopping)>;
  explicit LoopbackServer(Handler h) : handler_(std::move(h)) {
    listen_fd_ = ::socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC, 0);
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    a.sin_port = 0;
    if (listen_fd_ < 0 || ::bind(listen_fd_, reinterpret_cast<sockaddr*>(&a), sizeof a) != 0 ||
        ::listen(listen_fd_, 16) != 0)
      throw std::runtime_error("loopback server: cannot listen");
    socklen_t len = sizeof a;
    ::getsockname(listen_fd_, reinterpret_cast<sockaddr*>(&a), &len);
    port_ = ntohs(a.sin_port);
    accept_thread_ = std::thread([this] { accept_loop(); });
  }
  ~LoopbackServer() {
    stopping_ = true;
    accept_thread_.join();
    {
      std::lock_guard<std::mutex> lock(mu_);
      for (int fd : open_fds_) ::shutdown(fd, SHUT_RDWR);
    }
    for (auto& t : conn_threads_) t.join();
    ::close(listen_fd_);
  }
  std::string url(const std::string& path) const { return "http://127.0.0.1:" + std::to_string(port_) + path; }
  std::vector<Request> requests() const {
    std::lock_guard<std::mutex> lock(mu_);
    return requests_;
  }

 private:
  void accept_loop() {
    while (!stopping_) {
      pollfd p{listen_fd_, POLLIN, 0};
      if (::poll(&p, 1, 50) <= 0) continue;
      const int fd = ::accept4(listen_fd_, nullptr, nullptr, SOCK_CLOEXEC);
      if (fd < 0) continue;
      std::lock_guard<std::mutex> lock(mu_);
      open_fds_.push_back(fd);
      conn_threads_.emplace_back([this, fd] { serve(fd); });
    }
  }
  void serve(int fd) {
    std::string in;
    char buf[4096];
    while (in.find("\r\n\r\n") == std::string::npos && !stopping_) {
      pollfd p{fd, POLLIN, 0};
      if (::poll(&p, 1, 50) <= 0) continue;
      const ssize_t n = ::recv(fd, buf, sizeof buf, 0);
      if (n <= 0) break;
      in.append(buf, size_t(n));
    }
    if (in.find("\r\n\r\n") != std::string::npos) {
      Request r;
      const size_t sp1 = in.find(' '), sp2 = in.find(' ', sp1 + 1);
      r.target = in.substr(sp1 + 1, sp2 - sp1 - 1);
      const size_t q = r.target.find('?');
      r.path = r.target.substr(0, q);
      r.query = q == std::string::npos ? "" : r.target.substr(q + 1);
      for (size_t b = in.find("\r\n") + 2, e; (e = in.find("\r\n", b)) != std::string::npos && e > b; b = e + 2) {
        const std::string line = in.substr(b, e - b);
        const size_t colon = line.find(':');
        if (colon == std::string::npos) continue;
        std::string name = line.substr(0, colon);
        for (char& c : name) c = char(std::tolower(static_cast<unsigned char>(c)));
        r.headers[name] = line.substr(line.find_first_not_of(' ', colon + 1));
      }
      {
        std::lock_guard<std::mutex> lock(mu_);
        requests_.push_back(r);
      }
      handler_(r, fd, stopping_);
    }
    std::lock_guard<std::mutex> lock(mu_);
    open_fds_.erase(std::find(open_fds_.begin(), open_fds_.end(), fd));
    ::close(fd);
  }

  Handler handler_;
  int listen_fd_ = -1, port_ = 0;
  std::atomic<bool> stopping_{false};
  std::thread accept_thread_;
  mutable std::mutex mu_;
  std::vector<std::thread> conn_threads_;
  std::vector<int> open_fds_;
  std::vector<Request> requests_;
};

const std::string& tiny_bytes() {
  static const std::string b = ckpt_test::slurp(test::fixtures_dir() + "/model/tiny_reference.pt");
  return b;
}

std::string query_param(const std::string& query, const std::string& name) {
  for (size_t b = 0; b <= query.size();) {
    size_t e = query.find('&', b);
    if (e == std::string::npos) e = query.size();
    const std::string kv = query.substr(b, e - b);
    if (kv.rfind(name + "=", 0) == 0) return kv.substr(name.size() + 1);
    b = e + 1;
  }
  return "";
}

constexpr const char* kId7 = "1IERM76szBQq9oAMoFw1Sbgp3kx97_Kib";

// Today's virus-scan warning page of drive.usercontent.google.com (its shape as gdown parses it).
std::string virus_scan_page(const std::string& action, const std::string& id) {
  return "<!DOCTYPE html><html><head><title>Google Drive - Virus scan warning</title><meta http-equiv=\"content-type\" "
         "content=\"text/html; charset=utf-8\"/></head><body><div class=\"uc-main\"><div id=\"uc-text\"><p "
         "class=\"uc-warning-caption\">Google Drive can't scan this file for viruses.</p><p "
         "class=\"uc-warning-subcaption\"><span class=\"uc-name-size\"><a href=\"/open?id=" +
         id +
         "\">treemeshgpt_7bit.pt</a> (1.6G)</span> is too large for Google to scan for viruses. Would you still like "
         "to download this file?</p><form id=\"download-form\" action=\"" +
         action +
         "\" method=\"get\"><input type=\"submit\" id=\"uc-download-link\" class=\"goog-inline-block jfk-button "
         "jfk-button-action\" value=\"Download anyway\"/><input type=\"hidden\" name=\"id\" value=\"" +
         id +
         "\"><input type=\"hidden\" name=\"export\" value=\"download\"><input type=\"hidden\" name=\"confirm\" "
         "value=\"t\"><input type=\"hidden\" name=\"uuid\" value=\"5ca1ab1e-0000-4000-8000-000000000001\"></form></div>"
         "</div></body></html>";
}

const std::string kQuotaPage =
    "<!DOCTYPE html><html><head><title>Google Drive - Quota exceeded</title></head><body><div class=\"uc-main\"><div "
    "id=\"uc-text\"><p class=\"uc-error-caption\">Sorry, you can&#39;t view or download this file at this time.</p><p "
    "class=\"uc-error-subcaption\">Too many users have viewed or downloaded this file recently. Please try accessing "
    "the file again later.</p></div></div></body></html>";

// The Drive imitation: /uc redirects to /download (as drive.google.com does to
// drive.usercontent.google.com), which answers the confirmation page and a cookie; the form
// submitted with that cookie gets the file.
struct FakeDrive {
  std::string file = tiny_bytes();
  bool quota = false;                   // /download answers the quota-exceeded page
  std::atomic<int> file_requests{0};
  std::optional<size_t> cut_first_at;   // the first file response stops after so many bytes
  std::string base;                     // set once the server is up

  void handle(const Request& r, int fd) {
    if (r.path == "/uc") {
      respond(fd, 303, "See Other",
              {"Location: " + base + "/download?id=" + query_param(r.query, "id") + "&export=download",
               "Set-Cookie: NID=511=drive-session; Path=/"},
              "");
    } else if (r.path == "/download" && quota) {
      respond(fd, 200, "OK", {"Content-Type: text/html; charset=utf-8"}, kQuotaPage);
    } else if (r.path == "/download" && query_param(r.query, "confirm").empty()) {
      respond(fd, 200, "OK", {"Content-Type: text/html; charset=utf-8", "Set-Cookie: download_warning_13058=t; Path=/"},
              virus_scan_page(base + "/download", query_param(r.query, "id")));
    } else if (r.path == "/download") {
      if (r.header("cookie").find("download_warning_13058=t") == std::string::npos ||
          query_param(r.query, "uuid").empty()) {
        respond(fd, 403, "Forbidden", {"Content-Type: text/html"}, "<html><title>no cookie</title></html>");
        return;
      }
      const int n = file_requests++;
      serve_file(fd, r, file, {"Content-Disposition: attachment; filename=\"treemeshgpt_7bit.pt\""}, true,
                 n == 0 ? cut_first_at : std::nullopt);
    } else {
      respond(fd, 404, "Not Found", {"Content-Type: text/plain"}, "no such page");
    }
  }
};

class ModelStore : public ::testing::Test {
 protected:
  void SetUp() override {
    // A proxy of this machine's environment must not see loopback requests.
    ::setenv("no_proxy", "127.0.0.1,localhost", 1);
    ::setenv("NO_PROXY", "127.0.0.1,localhost", 1);
    if (!http_available()) GTEST_SKIP() << "built without libcurl";
    root = test::temp_dir();
    s.dir = root + "/models";
    s.http.retries = 0;
    s.http.backoff_s = 0.01;
    s.http.connect_timeout_s = 10;
    s.http.low_speed_time_s = 20;  // generous: only the timeout test waits for it
    s.http.progress = false;
    s.log = [this](const std::string& line) {
      std::lock_guard<std::mutex> lock(log_mu);
      log.push_back(line);
    };
  }
  void TearDown() override {
    std::error_code ec;
    if (!root.empty()) fs::remove_all(root, ec);
  }
  bool logged(const std::string& part) {
    std::lock_guard<std::mutex> lock(log_mu);
    for (const auto& l : log)
      if (l.find(part) != std::string::npos) return true;
    return false;
  }
  std::string all_log() {
    std::lock_guard<std::mutex> lock(log_mu);
    std::string r;
    for (const auto& l : log) r += l + "\n";
    return r;
  }
  // The message of the Error `f` throws ("" and a failure when it throws none).
  template <typename F>
  std::string error_of(F&& f) {
    try {
      f();
    } catch (const Error& e) {
      return e.what();
    }
    ADD_FAILURE() << "no Error thrown";
    return "";
  }
  std::string manifest_sha(const std::string& path) {
    return nlohmann::json::parse(ckpt_test::slurp(path + ".manifest.json")).at("sha256").get<std::string>();
  }

  std::string root;
  ModelStoreSettings s;
  std::mutex log_mu;
  std::vector<std::string> log;
};

bool exists(const std::string& p) {
  std::error_code ec;
  return fs::exists(fs::symlink_status(p, ec));
}

}  // namespace

TEST(ModelStorePages, DriveConfirmationPageForms) {
  const std::string id = kId7;
  // today's download form: the action plus its hidden inputs
  EXPECT_EQ(drive_confirmation_url(virus_scan_page("https://drive.usercontent.google.com/download", id),
                                   "https://drive.usercontent.google.com/download?id=" + id + "&export=download"),
            "https://drive.usercontent.google.com/download?id=" + id +
                "&export=download&confirm=t&uuid=5ca1ab1e-0000-4000-8000-000000000001");
  // an action with a query of its own keeps it, the inputs replacing equal names
  EXPECT_EQ(drive_confirmation_url("<html><form id='download-form' action='/download?id=X&amp;authuser=0' "
                                   "method='get'><input type='hidden' name='id' value='Y'><input type=hidden "
                                   "name=confirm value=t></form></html>",
                                   "https://drive.usercontent.google.com/x"),
            "https://drive.usercontent.google.com/download?id=Y&authuser=0&confirm=t");
  // the older link, resolved against the page's origin
  EXPECT_EQ(drive_confirmation_url("<html><a id=\"uc-download-link\" href=\"/uc?export=download&amp;confirm=AbCd&amp;id=" +
                                       id + "\">Download anyway</a></html>",
                                   "https://docs.google.com/uc?export=download&id=" + id),
            "https://docs.google.com/uc?export=download&confirm=AbCd&id=" + id);
  // a script's downloadUrl
  EXPECT_EQ(drive_confirmation_url("<html><script>var x = {\"downloadUrl\":\"https://doc-0k.googleusercontent.com/"
                                   "d\\u003fid\\u003d1\\u0026e\\u003ddownload\"};</script></html>",
                                   "https://drive.google.com/uc"),
            "https://doc-0k.googleusercontent.com/d\\u003fid=1&e=download");
  // the quota page says why; a page without a link says what may be wrong
  try {
    drive_confirmation_url(kQuotaPage, "https://drive.usercontent.google.com/download");
    ADD_FAILURE() << "no error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("Google Drive refused the download: Too many users have viewed"),
              std::string::npos)
        << e.what();
  }
  try {
    drive_confirmation_url("<html><head><title>Sign in</title></head></html>", "https://drive.google.com/uc");
    ADD_FAILURE() << "no error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("without a download link ('Sign in')"), std::string::npos) << e.what();
  }
  EXPECT_TRUE(looks_like_html("\xEF\xBB\xBF  \n<!DOCTYPE html><html>"));
  EXPECT_TRUE(looks_like_html("<html lang=en>"));
  EXPECT_FALSE(looks_like_html(tiny_bytes().substr(0, 1024)));
  EXPECT_FALSE(looks_like_html("<not a page"));
  EXPECT_EQ(html_page_summary(kQuotaPage).rfind("Too many users have viewed", 0), 0u);
  EXPECT_EQ(html_page_summary(virus_scan_page("/download", id)), "Google Drive - Virus scan warning");
}

TEST(ModelStoreSpecs, NamesAddressesAndTheHub) {
  ModelStoreSettings s;
  s.drive_url = "http://127.0.0.1:1/";
  s.hub_url = "https://hub.example";
  const ModelSpec p = parse_model_spec("9bit", s);
  EXPECT_EQ(p.file, "treemeshgpt_9bit.pt");
  EXPECT_EQ(p.url, "http://127.0.0.1:1/uc?export=download&id=19Auv48x7kgoODRS7dij8QijWzDqRjq97");
  EXPECT_TRUE(p.google_drive);
  EXPECT_EQ(p.quant_bits, 9);
  const ModelSpec h = parse_model_spec("hf:some-org/tree mesh/sub/model.safetensors", s);
  EXPECT_EQ(h.url, "https://hub.example/some-org/tree%20mesh/resolve/main/sub/model.safetensors");
  EXPECT_EQ(h.file, "some-org--tree_mesh--sub--model.safetensors");
  EXPECT_TRUE(h.hub);
  const ModelSpec u = parse_model_spec("https://example.com/w/my%20model.pt?download=1", s);
  EXPECT_EQ(u.url, "https://example.com/w/my%20model.pt?download=1");
  EXPECT_EQ(u.file, "my_model.pt");
  EXPECT_FALSE(u.google_drive);
  EXPECT_EQ(parse_model_spec("https://example.com/", s).file, "model");
  EXPECT_EQ(parse_model_spec("https://example.com/..", s).file, "model");
  const ModelSpec d = parse_model_spec("https://drive.google.com/file/d/ABC_12/view?usp=sharing", s);
  EXPECT_TRUE(d.google_drive);
  EXPECT_EQ(d.url, "https://drive.google.com/uc?export=download&id=ABC_12");
  for (const char* bad : {"hf:org/repo", "hf:org//file", "hf:org/repo/../x", "https://"}) {
    EXPECT_THROW(parse_model_spec(bad, s), Error) << bad;
  }
  EXPECT_TRUE(is_store_spec("7bit"));
  EXPECT_TRUE(is_store_spec("hf:a/b/c"));
  EXPECT_FALSE(is_store_spec("model.pt"));
  EXPECT_FALSE(is_store_spec("random:tiny"));
}

TEST_F(ModelStore, DirectDownloadIsValidatedAndRecorded) {
  LoopbackServer srv([](const Request& r, int fd, const std::atomic<bool>&) {
    if (r.path == "/w/tiny_reference.pt") serve_file(fd, r, tiny_bytes());
    else respond(fd, 404, "Not Found", {}, "");
  });
  const std::string url = srv.url("/w/tiny_reference.pt");
  const StoreResult r = fetch_model(url, s);
  EXPECT_TRUE(r.fetched);
  EXPECT_EQ(r.path, s.dir + "/tiny_reference.pt");
  EXPECT_EQ(ckpt_test::slurp(r.path), tiny_bytes());
  const std::string want = sha256_file(test::fixtures_dir() + "/model/tiny_reference.pt");
  EXPECT_EQ(r.sha256, want);
  EXPECT_EQ(manifest_sha(r.path), want);
  EXPECT_FALSE(exists(r.path + ".partial"));
  // a later load checks the hash and downloads nothing
  const size_t requests = srv.requests().size();
  const StoreResult again = ensure_model(url, s);
  EXPECT_FALSE(again.fetched);
  EXPECT_EQ(again.sha256, want);
  EXPECT_EQ(srv.requests().size(), requests);
  const auto listed = list_models(s, true);
  ASSERT_EQ(listed.size(), 1u);
  EXPECT_EQ(listed[0].name, "tiny_reference.pt");
  EXPECT_EQ(listed[0].sha256, want);
  EXPECT_EQ(listed[0].bytes, int64_t(tiny_bytes().size()));
  EXPECT_TRUE(listed[0].ok) << listed[0].status;
  EXPECT_EQ(listed[0].url, url);
}

TEST_F(ModelStore, GoogleDriveConfirmationFlow) {
  FakeDrive drive;
  LoopbackServer srv([&](const Request& r, int fd, const std::atomic<bool>&) { drive.handle(r, fd); });
  drive.base = srv.url("");
  s.drive_url = srv.url("");
  const StoreResult r = fetch_model("7bit", s);
  EXPECT_EQ(r.path, s.dir + "/treemeshgpt_7bit.pt");
  EXPECT_EQ(ckpt_test::slurp(r.path), tiny_bytes());
  const auto reqs = srv.requests();
  ASSERT_EQ(reqs.size(), 3u);
  EXPECT_EQ(reqs[0].target, std::string("/uc?export=download&id=") + kId7);
  EXPECT_EQ(reqs[1].target, std::string("/download?id=") + kId7 + "&export=download");
  EXPECT_EQ(reqs[2].path, "/download");
  EXPECT_EQ(query_param(reqs[2].query, "confirm"), "t");
  EXPECT_EQ(query_param(reqs[2].query, "uuid"), "5ca1ab1e-0000-4000-8000-000000000001");
  EXPECT_NE(reqs[2].header("cookie").find("download_warning_13058=t"), std::string::npos);
  EXPECT_NE(reqs[2].header("cookie").find("NID=511=drive-session"), std::string::npos);
  EXPECT_TRUE(logged("virus-scan page")) << all_log();
  const nlohmann::json m = nlohmann::json::parse(ckpt_test::slurp(r.path + ".manifest.json"));
  EXPECT_EQ(m["source"], "7bit");
  EXPECT_EQ(m["how"], "fetched");
  EXPECT_EQ(m["format"], "pytorch-zip");
}

TEST_F(ModelStore, CutOffHalfWayThenResumedWithRange) {
  FakeDrive drive;
  const size_t half = tiny_bytes().size() / 2;
  drive.cut_first_at = half;
  LoopbackServer srv([&](const Request& r, int fd, const std::atomic<bool>&) { drive.handle(r, fd); });
  drive.base = s.drive_url = srv.url("");
  // no retries: the run fails and keeps what it got
  const std::string err = error_of([&] { fetch_model("7bit", s); });
  EXPECT_NE(err.find("cannot fetch 7bit"), std::string::npos) << err;
  const std::string dest = s.dir + "/treemeshgpt_7bit.pt";
  EXPECT_FALSE(exists(dest));
  ASSERT_TRUE(exists(dest + ".partial"));
  EXPECT_EQ(fs::file_size(dest + ".partial"), half);
  // the next run asks for the rest only
  const StoreResult r = fetch_model("7bit", s);
  EXPECT_EQ(ckpt_test::slurp(r.path), tiny_bytes());
  EXPECT_FALSE(exists(dest + ".partial"));
  const auto reqs = srv.requests();
  EXPECT_EQ(reqs.back().header("range"), "bytes=" + std::to_string(half) + "-");
  EXPECT_TRUE(logged("resuming")) << all_log();
}

TEST_F(ModelStore, CutOffIsRetriedWithinOneRun) {
  std::atomic<int> n{0};
  const size_t cut = tiny_bytes().size() / 3;
  LoopbackServer srv([&](const Request& r, int fd, const std::atomic<bool>&) {
    serve_file(fd, r, tiny_bytes(), {}, true, n++ == 0 ? std::optional<size_t>(cut) : std::nullopt);
  });
  s.http.retries = 2;
  const StoreResult r = fetch_model(srv.url("/tiny.pt"), s);
  EXPECT_EQ(ckpt_test::slurp(r.path), tiny_bytes());
  const auto reqs = srv.requests();
  ASSERT_EQ(reqs.size(), 2u);
  EXPECT_EQ(reqs[0].header("range"), "");
  EXPECT_EQ(reqs[1].header("range"), "bytes=" + std::to_string(cut) + "-");
  EXPECT_TRUE(logged("attempt 1 of 3 failed")) << all_log();
}

TEST_F(ModelStore, ServerIgnoringRangeStartsAgainFromZero) {
  LoopbackServer srv([](const Request& r, int fd, const std::atomic<bool>&) {
    serve_file(fd, r, tiny_bytes(), {}, /*honour_range=*/false);
  });
  fs::create_directories(s.dir);
  // a partial whose bytes are not the file's: appended to, the result would be corrupt
  ckpt_test::spit(s.dir + "/tiny.pt.partial", std::string(300000, 'x'));
  const StoreResult r = fetch_model(srv.url("/tiny.pt"), s);
  EXPECT_EQ(ckpt_test::slurp(r.path), tiny_bytes());
  EXPECT_EQ(srv.requests().at(0).header("range"), "bytes=300000-");
  EXPECT_TRUE(logged("ignored Range")) << all_log();
}

TEST_F(ModelStore, CompletePartialIsFinishedWithoutDownloading) {
  LoopbackServer srv([](const Request& r, int fd, const std::atomic<bool>&) { serve_file(fd, r, tiny_bytes()); });
  fs::create_directories(s.dir);
  ckpt_test::spit(s.dir + "/tiny.pt.partial", tiny_bytes());  // a run that died before its checks
  const StoreResult r = fetch_model(srv.url("/tiny.pt"), s);
  EXPECT_EQ(ckpt_test::slurp(r.path), tiny_bytes());
  EXPECT_EQ(srv.requests().at(0).header("range"), "bytes=" + std::to_string(tiny_bytes().size()) + "-");
}

TEST_F(ModelStore, HtmlPageInsteadOfWeightsIsRefused) {
  LoopbackServer srv([](const Request& r, int fd, const std::atomic<bool>&) {
    if (r.path == "/typed.pt") respond(fd, 200, "OK", {"Content-Type: text/html; charset=utf-8"}, kQuotaPage);
    else respond(fd, 200, "OK", {"Content-Type: application/octet-stream"}, kQuotaPage);  // mislabelled
  });
  for (const char* path : {"/typed.pt", "/untyped.pt"}) {
    const std::string err = error_of([&] { fetch_model(srv.url(path), s); });
    EXPECT_NE(err.find("HTML page"), std::string::npos) << err;
    EXPECT_NE(err.find("Too many users have viewed"), std::string::npos) << err;
    EXPECT_NE(err.find("put it at " + s.dir + path), std::string::npos) << err;
    EXPECT_FALSE(exists(s.dir + path));
    EXPECT_FALSE(exists(s.dir + path + ".partial"));
  }
  // Drive's own quota page in its flow
  FakeDrive drive;
  drive.quota = true;
  LoopbackServer dsrv([&](const Request& r, int fd, const std::atomic<bool>&) { drive.handle(r, fd); });
  drive.base = s.drive_url = dsrv.url("");
  const std::string err = error_of([&] { fetch_model("7bit", s); });
  EXPECT_NE(err.find("Google Drive refused the download: Too many users"), std::string::npos) << err;
  EXPECT_NE(err.find("gdown " + std::string(kId7)), std::string::npos) << err;
  EXPECT_FALSE(exists(s.dir + "/treemeshgpt_7bit.pt"));
  // the page a browser saved under the weights' name is refused at load, saying what it is
  s.offline = true;
  ckpt_test::spit(s.dir + "/treemeshgpt_7bit.pt", virus_scan_page("/download", kId7));
  const std::string load = error_of([&] { ensure_model("7bit", s); });
  EXPECT_NE(load.find("an HTML page ('Google Drive - Virus scan warning'), not weights"), std::string::npos) << load;
  EXPECT_FALSE(exists(s.dir + "/treemeshgpt_7bit.pt.manifest.json"));
}

TEST_F(ModelStore, WrongModelIsRefused) {
  // the 7-bit fixture served as the 9-bit model
  FakeDrive drive;
  LoopbackServer srv([&](const Request& r, int fd, const std::atomic<bool>&) { drive.handle(r, fd); });
  drive.base = s.drive_url = srv.url("");
  const std::string err = error_of([&] { fetch_model("9bit", s); });
  EXPECT_NE(err.find("not the 9-bit one"), std::string::npos) << err;
  EXPECT_FALSE(exists(s.dir + "/treemeshgpt_9bit.pt"));
  // a weights file of another layout
  LoopbackServer other([](const Request& r, int fd, const std::atomic<bool>&) {
    serve_file(fd, r, ckpt_test::slurp(ckpt_test::fixture("views.pt")));
  });
  const std::string e2 = error_of([&] { fetch_model(other.url("/views.pt"), s); });
  EXPECT_NE(e2.find("not the reference TreeMeshGPT layout"), std::string::npos) << e2;
}

TEST_F(ModelStore, WrongChecksumOnLaterLoad) {
  LoopbackServer srv([](const Request& r, int fd, const std::atomic<bool>&) { serve_file(fd, r, tiny_bytes()); });
  const std::string url = srv.url("/tiny.pt");
  const StoreResult r = fetch_model(url, s);
  // the same size, one byte changed (inside tensor data: the layout still parses)
  std::string bytes = tiny_bytes();
  bytes[bytes.size() / 2] = char(bytes[bytes.size() / 2] ^ 0x5a);
  ckpt_test::spit(r.path, bytes);
  std::string err = error_of([&] { ensure_model(url, s); });
  EXPECT_NE(err.find("does not match " + r.sha256 + " recorded in " + r.path + ".manifest.json"), std::string::npos)
      << err;
  const auto listed = list_models(s, true);
  ASSERT_EQ(listed.size(), 1u);
  EXPECT_FALSE(listed[0].ok);
  // another file under its name
  ckpt_test::spit(r.path, ckpt_test::slurp(ckpt_test::fixture("tiny_fp32.pt")));
  err = error_of([&] { ensure_model(url, s); });
  EXPECT_NE(err.find("the file changed since"), std::string::npos) << err;
  // `model fetch --force` replaces it
  EXPECT_TRUE(fetch_model(url, s, /*force=*/true).fetched);
  EXPECT_NO_THROW(ensure_model(url, s));
}

TEST_F(ModelStore, ServerThatNeverAnswersTimesOut) {
  LoopbackServer srv([](const Request&, int, const std::atomic<bool>& stopping) {
    while (!stopping) std::this_thread::sleep_for(std::chrono::milliseconds(20));  // accepted, never answered
  });
  s.http.low_speed_time_s = 1;
  s.http.retries = 1;
  const auto t0 = std::chrono::steady_clock::now();
  const std::string err = error_of([&] { fetch_model(srv.url("/tiny.pt"), s); });
  const double took = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  EXPECT_NE(err.find("timed out"), std::string::npos) << err;
  EXPECT_NE(err.find("(2 attempts)"), std::string::npos) << err;
  EXPECT_NE(err.find(srv.url("/tiny.pt")), std::string::npos) << err;
  EXPECT_LT(took, 60.0);  // 2 x 1 s here; the default would be minutes
  EXPECT_EQ(srv.requests().size(), 2u);
  EXPECT_FALSE(exists(s.dir + "/tiny.pt"));
  EXPECT_FALSE(exists(s.dir + "/tiny.pt.partial"));  // no byte came: no empty partial either
}

TEST_F(ModelStore, RefusedConnectionSaysWhereToPutTheFile) {
  std::string url;
  {
    LoopbackServer gone([](const Request&, int, const std::atomic<bool>&) {});
    url = gone.url("/tiny.pt");
  }  // closed: nothing listens on that port now
  const std::string err = error_of([&] { fetch_model(url, s); });
  EXPECT_NE(err.find("cannot fetch " + url), std::string::npos) << err;
  EXPECT_NE(err.find("GET " + url), std::string::npos) << err;
  EXPECT_NE(err.find("download " + url + " by hand and put it at " + s.dir + "/tiny.pt"), std::string::npos) << err;
  EXPECT_EQ(err.find('\n'), std::string::npos) << err;
  s.offline = true;
  const std::string off = error_of([&] { ensure_model("9bit", s); });
  EXPECT_NE(off.find("treemeshgpt_9bit.pt not found in"), std::string::npos) << off;
  EXPECT_NE(off.find("$TREEMESH_OFFLINE is set"), std::string::npos) << off;
  EXPECT_NE(off.find("https://drive.google.com/uc?id=19Auv48x7kgoODRS7dij8QijWzDqRjq97"), std::string::npos) << off;
}

TEST_F(ModelStore, FullDiskOrUnwritableFolderLeavesNoFileUnderTheFinalName) {
  LoopbackServer srv([](const Request& r, int fd, const std::atomic<bool>&) { serve_file(fd, r, tiny_bytes()); });
  // a full disk: the partial file is /dev/full, where every write fails with ENOSPC
  fs::create_directories(s.dir);
  fs::create_symlink("/dev/full", s.dir + "/tiny.pt.partial");
  std::string err = error_of([&] { fetch_model(srv.url("/tiny.pt"), s); });
  EXPECT_NE(err.find("No space left on device"), std::string::npos) << err;
  EXPECT_NE(err.find(s.dir + "/tiny.pt.partial"), std::string::npos) << err;
  EXPECT_FALSE(exists(s.dir + "/tiny.pt"));
  EXPECT_FALSE(exists(s.dir + "/tiny.pt.manifest.json"));
  // a folder that cannot be made (its parent is a file): named, with the way out
  ckpt_test::spit(root + "/a-file", "x");
  ModelStoreSettings bad = s;
  bad.dir = root + "/a-file/models";
  err = error_of([&] { fetch_model(srv.url("/tiny.pt"), bad); });
  EXPECT_NE(err.find("cannot create the model folder " + bad.dir), std::string::npos) << err;
  EXPECT_NE(err.find("$TREEMESH_MODEL_DIR"), std::string::npos) << err;
  // a read-only folder (permissions do not hold for root)
  if (::geteuid() != 0) {
    ModelStoreSettings ro = s;
    ro.dir = root + "/read-only";
    fs::create_directories(ro.dir);
    fs::permissions(ro.dir, fs::perms::owner_read | fs::perms::owner_exec);
    err = error_of([&] { fetch_model(srv.url("/tiny.pt"), ro); });
    EXPECT_NE(err.find("cannot write " + ro.dir + "/tiny.pt.partial"), std::string::npos) << err;
    EXPECT_FALSE(exists(ro.dir + "/tiny.pt"));
    fs::permissions(ro.dir, fs::perms::owner_all);
  }
}

TEST_F(ModelStore, HubFileThroughItsRedirect) {
  LoopbackServer srv([](const Request& r, int fd, const std::atomic<bool>&) {
    if (r.path == "/hub/some-org/treemesh/resolve/main/weights/tiny.pt")
      respond(fd, 302, "Found", {"Location: /cdn/blob-0123"}, "");  // the hub sends files to its CDN
    else if (r.path == "/cdn/blob-0123")
      serve_file(fd, r, tiny_bytes());
    else
      respond(fd, 404, "Not Found", {}, "");
  });
  s.hub_url = srv.url("/hub");
  s.hub_token = "hf_test_token";
  const StoreResult r = fetch_model("hf:some-org/treemesh/weights/tiny.pt", s);
  EXPECT_EQ(r.path, s.dir + "/some-org--treemesh--weights--tiny.pt");
  EXPECT_EQ(ckpt_test::slurp(r.path), tiny_bytes());
  const auto reqs = srv.requests();
  ASSERT_EQ(reqs.size(), 2u);
  EXPECT_EQ(reqs[0].header("authorization"), "Bearer hf_test_token");
  // a missing hub file is one line with the status
  const std::string err = error_of([&] { fetch_model("hf:some-org/treemesh/missing.pt", s); });
  EXPECT_NE(err.find("HTTP 404"), std::string::npos) << err;
}

TEST_F(ModelStore, ProgressLinesWhenNotATerminal) {
  LoopbackServer srv([](const Request& r, int fd, const std::atomic<bool>&) { serve_file(fd, r, tiny_bytes()); });
  s.http.progress = true;
  s.http.progress_every_s = 0;  // a line per update: the final one is what is checked
  ::testing::internal::CaptureStderr();  // a file, not a terminal: lines, not a bar redrawn in place
  fetch_model(srv.url("/tiny.pt"), s);
  const std::string err = ::testing::internal::GetCapturedStderr();
  EXPECT_NE(err.find("tiny.pt ["), std::string::npos) << err.substr(0, 2000);
  EXPECT_NE(err.find("/s"), std::string::npos);
  EXPECT_NE(err.find(" in "), std::string::npos);  // the final line's total time
}

// resolve_model, as every --model option uses it: a published name fetched into
// $TREEMESH_MODEL_DIR, found there later, refused when it changed, and the offline message.
TEST_F(ModelStore, ResolveModelUsesTheStore) {
  FakeDrive drive;
  LoopbackServer srv([&](const Request& r, int fd, const std::atomic<bool>&) { drive.handle(r, fd); });
  drive.base = srv.url("");
  struct Env {
    std::vector<std::pair<std::string, std::optional<std::string>>> saved;
    void set(const std::string& k, const char* v) {
      const char* old = std::getenv(k.c_str());
      saved.emplace_back(k, old ? std::optional<std::string>(old) : std::nullopt);
      if (v)
        ::setenv(k.c_str(), v, 1);
      else
        ::unsetenv(k.c_str());
    }
    ~Env() {
      for (auto it = saved.rbegin(); it != saved.rend(); ++it) {
        if (it->second)
          ::setenv(it->first.c_str(), it->second->c_str(), 1);
        else
          ::unsetenv(it->first.c_str());
      }
    }
  } env;
  env.set("TREEMESH_MODEL_DIR", s.dir.c_str());
  env.set("TREEMESH_DRIVE_URL", drive.base.c_str());
  env.set("TREEMESH_FETCH_RETRIES", "0");
  env.set("TREEMESH_OFFLINE", nullptr);
  ::testing::internal::CaptureStderr();
  const ModelChoice c = resolve_model("7bit");
  const std::string said = ::testing::internal::GetCapturedStderr();
  EXPECT_EQ(c.path, s.dir + "/treemeshgpt_7bit.pt");
  EXPECT_EQ(c.source, "fetched into $TREEMESH_MODEL_DIR");
  EXPECT_NE(said.find("fetch: --model 7bit: treemeshgpt_7bit.pt is not in " + s.dir), std::string::npos) << said;
  EXPECT_EQ(resolve_model("7bit").source, "$TREEMESH_MODEL_DIR");
  std::string bytes = tiny_bytes();
  bytes[bytes.size() / 3] = char(bytes[bytes.size() / 3] ^ 1);
  ckpt_test::spit(c.path, bytes);
  const std::string err = error_of([&] { resolve_model("7bit"); });
  EXPECT_NE(err.find("does not match"), std::string::npos) << err;
  env.set("TREEMESH_OFFLINE", "1");
  const std::string off = error_of([&] { resolve_model("9bit"); });
  EXPECT_NE(off.find("treemeshgpt_9bit.pt not found in $TREEMESH_MODEL_DIR"), std::string::npos) << off;
  EXPECT_NE(off.find("sail-sg/TreeMeshGPT"), std::string::npos) << off;
  env.set("TREEMESH_FETCH_RETRIES", "lots");
  EXPECT_NE(error_of([&] { resolve_model("9bit"); }).find("$TREEMESH_FETCH_RETRIES=lots"), std::string::npos);
  // paths and random specs are not the store's
  EXPECT_EQ(resolve_model("random:tiny").source, "--model");
}

TEST_F(ModelStore, CliFetchAndList) {
  LoopbackServer srv([](const Request& r, int fd, const std::atomic<bool>&) {
    if (r.path == "/tiny.pt") serve_file(fd, r, tiny_bytes());
    else respond(fd, 404, "Not Found", {}, "");
  });
  const std::string env = "no_proxy=127.0.0.1 TREEMESH_OFFLINE= TREEMESH_FETCH_RETRIES=0 TREEMESH_MODEL_DIR=" + s.dir + " ";
  std::string out;
  ASSERT_EQ(test::run("(" + env + test::cli() + " model fetch " + srv.url("/tiny.pt") + " 2>" + root + "/err.txt)", &out), 0)
      << out << ckpt_test::slurp(root + "/err.txt");
  EXPECT_EQ(out, s.dir + "/tiny.pt\n");  // stdout: the path only
  const std::string said = ckpt_test::slurp(root + "/err.txt");
  EXPECT_NE(said.find("fetch: fetching " + srv.url("/tiny.pt")), std::string::npos) << said;
  EXPECT_NE(said.find("sha256 "), std::string::npos) << said;
  ASSERT_EQ(test::run(env + test::cli() + " model list --json", &out), 0) << out;
  const nlohmann::json j = nlohmann::json::parse(out);
  ASSERT_EQ(j["models"].size(), 1u);
  EXPECT_EQ(j["models"][0]["name"], "tiny.pt");
  EXPECT_EQ(j["models"][0]["ok"], true);
  EXPECT_EQ(j["models"][0]["sha256"], sha256_file(test::fixtures_dir() + "/model/tiny_reference.pt"));
  ASSERT_EQ(test::run(env + test::cli() + " model list", &out), 0) << out;
  EXPECT_NE(out.find("tiny.pt"), std::string::npos) << out;
  EXPECT_NE(out.find("yes"), std::string::npos) << out;
  // a failure is one line, exit 1; a spec that is none is a usage error
  EXPECT_EQ(test::run(env + test::cli() + " model fetch " + srv.url("/missing.pt") + " 2>&1", &out), 1) << out;
  EXPECT_NE(out.find("treemesh: error: cannot fetch " + srv.url("/missing.pt")), std::string::npos) << out;
  EXPECT_NE(out.find("HTTP 404"), std::string::npos) << out;
  EXPECT_EQ(test::run(env + test::cli() + " model fetch 8bit 2>&1", &out), 2) << out;
}

// A build without libcurl (-DCMAKE_DISABLE_FIND_PACKAGE_CURL=ON) says so in one line, with
// where a file fetched by hand goes; a file put there still loads.
TEST(ModelStoreWithoutCurl, SaysSoInOneLine) {
  if (http_available()) GTEST_SKIP() << "built with libcurl";
  ModelStoreSettings s;
  s.dir = test::temp_dir();
  s.log = [](const std::string&) {};
  try {
    fetch_model("7bit", s);
    ADD_FAILURE() << "no error";
  } catch (const Error& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("built without libcurl"), std::string::npos) << m;
    EXPECT_NE(m.find("put it at " + s.dir + "/treemeshgpt_7bit.pt"), std::string::npos) << m;
  }
  ckpt_test::spit(s.dir + "/treemeshgpt_7bit.pt", tiny_bytes());
  EXPECT_EQ(ensure_model("7bit", s).path, s.dir + "/treemeshgpt_7bit.pt");
  fs::remove_all(s.dir);
}
