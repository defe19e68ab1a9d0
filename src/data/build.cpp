// dataset build and merge drivers: input selection, the resumable journal, the worker
// threads of phase 1, and the summary table (see build.hpp).
#include "treemesh/util/json_limits.hpp"
#include "treemesh/data/build.hpp"

#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <mutex>
#include <thread>
#include <unordered_map>

#include "build_map.hpp"
#include "treemesh/util/byte_reader.hpp"
#include "treemesh/data/dataset.hpp"
#include "treemesh/data/progress.hpp"
#include "treemesh/error.hpp"
#include "treemesh/mesh/io.hpp"
#include "treemesh/util/file_io.hpp"
#include "treemesh/util/staging_folder.hpp"
#include "treemesh/version.hpp"

namespace fs = std::filesystem;

namespace treemesh {
namespace {
using detail::MapResult;
// Bumped whenever phase 1 changes what it produces, so old journals are not reused.
constexpr int kPipelineRevision = 7;

nlohmann::json options_json(const BuildOptions& o) {
  return {{"bits", o.bits},
          {"min_faces", o.min_faces},
          {"max_faces", o.max_faces},
          {"projection_filter", o.projection_filter},
          {"view_resolution", o.view_resolution},
          {"min_view_area", o.min_view_area},
          {"min_cluster_fraction", o.min_cluster_fraction},
          {"max_clusters", o.max_clusters},
          {"dedup", o.dedup},
          {"drop_nonmanifold", o.drop_nonmanifold},
          {"near_duplicate_iou", o.near_duplicate_iou},
          {"val_permille", o.val_permille},
          {"eval_sources", o.eval_sources},
          {"up", o.up},
          {"samples_per_shard", o.samples_per_shard}};
}

// The journal: one CRC-checked entry per mapped file, appended as workers finish, so a
// killed build resumes without redoing finished files. Entry: "TMDJ" u32 n payload u32 crc;
// payload = u32 meta length, meta JSON, sample record (candidates only).
class Journal {
 public:
  Journal(const fs::path& path, const nlohmann::json& header) : path_(path) {
    fs::create_directories(path.parent_path());
    const std::string header_text = header.dump();
    bool keep = false;
    if (fs::exists(path)) {
      const std::string bytes = read_file(path.string());
      ByteReader r(bytes, path.string());
      size_t good = 0;
      bool first = true;
      try {
        while (r.remaining() > 0) {
          if (r.bytes(4, "journal") != "TMDJ") break;
          uint32_t n = r.u32("journal");
          std::string_view payload = r.bytes(n, "journal");
          uint32_t crc = r.u32("journal");
          if (crc != crc32_of(payload)) break;
          ByteReader p(payload, path.string());
          uint32_t ml = p.u32("journal");
          std::string meta(p.bytes(ml, "journal"));
          if (first) {
            first = false;
            keep = meta == header_text;
            if (!keep) break;
          } else {
            MapResult m;
            m.meta = parse_untrusted_json(meta, "shard metadata");
            m.reason = m.meta.value("reason", "");
            m.detail = m.meta.value("detail", "");
            if (m.reason.empty()) m.meshes = decode_sample_record(p.bytes(p.remaining(), "journal"), path.string());
            entries_[m.meta.value("journal_key", "")] = std::move(m);
          }
          good = r.offset();
        }
      } catch (const std::exception&) {
        // a torn last entry: keep what came before it
      }
      if (keep) fs::resize_file(path, good);
    }
    if (!keep) {
      entries_.clear();
      std::ofstream(path, std::ios::binary | std::ios::trunc);
      append_raw(header_text, "");
    }
    out_.open(path, std::ios::binary | std::ios::app);
    if (!out_) fail("{}: cannot open for appending", path.string());
  }
  std::unordered_map<std::string, MapResult>& entries() { return entries_; }

  void append(const MapResult& m) {
    std::string meta = m.meta.dump();
    std::string rec = m.reason.empty() ? encode_sample_record(m.meshes) : "";
    std::lock_guard<std::mutex> lock(mu_);
    out_ << entry(meta, rec);
    out_.flush();
    if (!out_) fail("{}: cannot append (disk full?)", path_.string());
  }

 private:
  static std::string entry(const std::string& meta, const std::string& rec) {
    std::string payload;
    uint32_t ml = meta.size();
    payload.append(reinterpret_cast<const char*>(&ml), 4);
    payload += meta;
    payload += rec;
    std::string e = "TMDJ";
    uint32_t n = payload.size(), crc = crc32_of(payload);
    e.append(reinterpret_cast<const char*>(&n), 4);
    e += payload;
    e.append(reinterpret_cast<const char*>(&crc), 4);
    return e;
  }
  void append_raw(const std::string& meta, const std::string& rec) {
    std::ofstream o(path_, std::ios::binary | std::ios::app);
    o << entry(meta, rec);
  }
  fs::path path_;
  std::unordered_map<std::string, MapResult> entries_;
  std::ofstream out_;
  std::mutex mu_;
};

void check_options(const BuildOptions& o) {
  if (o.bits < 5 || o.bits > 10) fail("--bits {} outside 5..10", o.bits);
  if (o.shard_count < 1 || o.shard_index < 0 || o.shard_index >= o.shard_count)
    fail("--shard {}/{}: need 0 <= I < N", o.shard_index, o.shard_count);
  if (o.threads < 1) fail("--threads must be >= 1");
  if (o.min_faces > o.max_faces) fail("--min-faces {} > --max-faces {}", o.min_faces, o.max_faces);
  if (o.output.empty()) fail("no output folder (-o DATASET)");
  if (o.up != "auto" && o.up != "y" && o.up != "z") fail("--up must be auto, y or z");
  if (o.samples_per_shard < 1) fail("--samples-per-shard must be >= 1");
}

// A build writes into OUT.partial beside OUT and renames it over OUT at the end
// (StagingFolder, util/staging_folder.hpp), so a full disk or a kill never leaves a half-written OUT
// (an existing dataset stays readable until the new one is complete). The journal travels in
// OUT.partial/.work while building and stays in OUT/.work afterwards, so both an interrupted
// build and a rebuild resume.

// Refuses an OUT that holds something other than a dataset; returns OUT.partial, created.
// With `resume` an existing OUT.partial is kept and, when there is none, the journal of an
// earlier build in OUT is copied into it (through a temporary name: a kill leaves no torn
// copy). [O(journal size)]
StagingFolder begin_staging(const std::string& output, bool resume) {
  const StagingFolder st = staging_folder_for(output);
  const fs::path& out = st.out;
  std::error_code ec;
  if (fs::exists(out, ec) && !fs::is_directory(out, ec)) fail("{}: exists and is not a folder", out.string());
  if (fs::exists(out, ec) && !fs::is_empty(out, ec) && !fs::exists(out / "manifest.json", ec) &&
      !fs::exists(out / ".work", ec))
    fail("{}: exists and is not a dataset (no manifest.json): choose another folder", out.string());
  begin_staging_folder(st, "dataset build", resume);
  const fs::path journal = st.partial / ".work" / "journal.bin";
  const fs::path earlier = out / ".work" / "journal.bin";
  fs::create_directories(st.partial / ".work");
  if (resume && !fs::exists(journal, ec) && fs::exists(earlier, ec)) {
    fs::path tmp = journal;
    tmp += ".copy";
    fs::copy_file(earlier, tmp, fs::copy_options::overwrite_existing);
    fs::rename(tmp, journal);
  }
  return st;
}

// The one-line error of a build that stopped with its journal kept in OUT.partial.
[[noreturn]] void fail_kept(const std::exception& e, const StagingFolder& st) {
  fail("{} ({} kept: the same command resumes from it; {} is unchanged)", e.what(), st.partial.string(),
       st.out.string());
}

// Runs `write` into the staging folder; on failure says where the partial build was kept.
template <class F>
BuildSummary write_staged(const StagingFolder& st, bool keeps_journal, F&& write) {
  BuildSummary s;
  try {
    s = write();
  } catch (const std::exception& e) {
    if (keeps_journal) fail_kept(e, st);
    drop_staging_folder(st);
    throw;
  }
  finish_staging_folder(st);
  return s;
}

}  // namespace

BuildSummary build_dataset(const BuildOptions& opt) {
  check_options(opt);
  const auto t0 = std::chrono::steady_clock::now();
  auto all = detail::collect_inputs(opt.inputs);
  std::vector<detail::InputFile> files;
  for (size_t i = 0; i < all.size(); ++i)
    if (int(i % opt.shard_count) == opt.shard_index) files.push_back(all[i]);
  if (opt.progress)
    std::fprintf(stderr, "build: %zu mesh files found, %zu in shard %d/%d\n", all.size(),
                 files.size(), opt.shard_index, opt.shard_count);

  nlohmann::json options = options_json(opt);
  const StagingFolder st = begin_staging(opt.output, true);
  Journal journal(st.partial / ".work" / "journal.bin",
                  {{"treemesh_journal", 1}, {"treemesh", kVersion}, {"pipeline", kPipelineRevision}, {"options", options}});
  auto journal_key = [](const detail::InputFile& f) {
    return fmt::format("{}|{}|{}", f.key, f.size, f.mtime);
  };
  std::vector<MapResult> results(files.size());
  std::vector<size_t> todo;
  for (size_t i = 0; i < files.size(); ++i) {
    auto& e = journal.entries();
    if (auto it = e.find(journal_key(files[i])); it != e.end())
      results[i] = std::move(it->second);
    else
      todo.push_back(i);
  }
  if (opt.progress && todo.size() < files.size())
    std::fprintf(stderr, "build: resuming, %zu files already done\n", files.size() - todo.size());

  ProgressBar bar("build", int64_t(todo.size()), opt.progress);
  std::atomic<size_t> next{0};
  std::vector<std::thread> workers;
  std::exception_ptr error;
  std::mutex error_mu;
  for (int t = 0; t < std::min<int>(opt.threads, std::max<size_t>(1, todo.size())); ++t)
    workers.emplace_back([&] {
      for (size_t k; (k = next++) < todo.size();) {
        try {
          const size_t i = todo[k];
          MapResult r = detail::map_file(files[i], opt);
          r.meta["journal_key"] = journal_key(files[i]);
          if (!r.reason.empty()) {
            r.meta["reason"] = r.reason;
            r.meta["detail"] = r.detail;
          }
          journal.append(r);
          results[i] = std::move(r);
        } catch (...) {
          std::lock_guard<std::mutex> lock(error_mu);
          if (!error) error = std::current_exception();
        }
        bar.add();
      }
    });
  for (auto& w : workers) w.join();
  bar.finish();
  if (error) {
    try {
      std::rethrow_exception(error);
    } catch (const std::exception& e) {
      fail_kept(e, st);
    }
  }

  std::vector<MapResult> candidates;
  nlohmann::json rejected = nlohmann::json::array();
  for (auto& r : results) {
    if (r.reason.empty()) {
      candidates.push_back(std::move(r));
    } else {
      rejected.push_back({{"path", r.meta.value("path", "")},
                          {"source", r.meta.value("source", "")},
                          {"reason", r.reason},
                          {"detail", r.detail}});
    }
  }
  BuildOptions staged = opt;
  staged.output = st.partial.string();
  BuildSummary s = write_staged(st, true, [&] {
    return detail::reduce_and_write(std::move(candidates), std::move(rejected), options, staged,
                                    int64_t(files.size()), opt.shard_count > 1);
  });
  s.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return s;
}

BuildSummary merge_datasets(const std::vector<std::string>& inputs, const std::string& output,
                            bool progress) {
  if (inputs.empty()) fail("dataset merge: no inputs");
  const auto t0 = std::chrono::steady_clock::now();
  std::vector<MapResult> candidates;
  nlohmann::json rejected = nlohmann::json::array();
  nlohmann::json options;
  int64_t files = 0;
  for (const auto& in : inputs) {
    Dataset d = Dataset::open(in);
    const nlohmann::json& man = d.manifest();
    if (options.is_null()) {
      options = man.at("options");
    } else if (options != man.at("options")) {
      fail("{}: built with other options than {} (bits, filters or split differ)", in, inputs[0]);
    }
    files += man.value("files", int64_t(0));
    for (auto& r : man.at("rejected")) rejected.push_back(r);
    for (int64_t i = 0; i < d.size(); ++i) {
      MapResult m;
      m.meta = man.at("samples").at(i);
      for (const char* k : {"index", "split", "shard", "offset", "length", "crc32"}) m.meta.erase(k);
      m.meshes = d.load(i);
      candidates.push_back(std::move(m));
    }
  }
  const StagingFolder st = begin_staging(output, false);
  BuildOptions opt;
  opt.output = st.partial.string();
  opt.bits = options.at("bits");
  opt.near_duplicate_iou = options.at("near_duplicate_iou");
  opt.dedup = options.at("dedup");
  opt.val_permille = options.at("val_permille");
  opt.view_resolution = options.at("view_resolution");
  opt.samples_per_shard = options.at("samples_per_shard");
  opt.progress = progress;
  BuildSummary s = write_staged(st, false, [&] {
    return detail::reduce_and_write(std::move(candidates), std::move(rejected), options, opt, files, false);
  });
  s.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return s;
}

std::string format_summary(const BuildSummary& s) {
  std::string out;
  int64_t rejected = 0;
  for (auto& [k, v] : s.rejected) rejected += v;
  out += fmt::format("{} files: {} kept, {} rejected ({:.1f} s)\n", s.files, s.kept, rejected, s.seconds);
  out += fmt::format("{:<32} {:>8} {:>7}\n", "rejection reason", "meshes", "share");
  for (auto& [k, v] : s.rejected)
    out += fmt::format("{:<32} {:>8} {:>6.1f}%\n", k, v, s.files ? 100.0 * v / s.files : 0.0);
  out += fmt::format("{:<12} {:>8} {:>8} {:>8} {:>8}\n", "source", "train", "val", "eval", "total");
  std::map<std::string, int64_t> tot;
  for (auto& [src, m] : s.per_source) {
    int64_t t = 0;
    for (auto& [sp, n] : m) t += n, tot[sp] += n;
    const auto& counts = m;  // a structured binding cannot be captured in C++20 by clang 14
    auto get = [&](const char* k) { auto it = counts.find(k); return it == counts.end() ? int64_t(0) : it->second; };
    out += fmt::format("{:<12} {:>8} {:>8} {:>8} {:>8}\n", src, get("train"), get("val"), get("eval"), t);
  }
  int64_t all = 0;
  for (auto& [sp, n] : tot) all += n;
  out += fmt::format("{:<12} {:>8} {:>8} {:>8} {:>8}{}\n", "all", tot["train"], tot["val"], tot["eval"], all,
                     tot.count("unassigned") ? " (shard: split at merge)" : "");
  return out;
}

}  // namespace treemesh
