// A training run's folder and checkpoints (see run_checkpoint.hpp).
#include "run_checkpoint.hpp"

#include <fcntl.h>
#include <sys/file.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <memory>
#include <vector>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "treemesh/error.hpp"
#include "treemesh/train/trainer.hpp"
#include "treemesh/util/file_io.hpp"
#include "treemesh/util/json_limits.hpp"

namespace fs = std::filesystem;
using nlohmann::json;

namespace treemesh {
namespace {

void fsync_file(const fs::path& p) {
  FILE* f = std::fopen(p.c_str(), "rb");
  if (!f) return;
  ::fsync(fileno(f));
  std::fclose(f);
}

// Writes an archive to `path` through our own writer. LibTorch's save_to(path) checks the
// file position in the zip writer's destructor, so a full disk throws from a destructor and
// aborts the process; here the writer always reports the bytes as taken, remembers the
// first failure, and the failure becomes one Error after the archive is done. [O(bytes)]
void save_archive(torch::serialize::OutputArchive& a, const fs::path& path) {
  std::unique_ptr<FILE, int (*)(FILE*)> f(std::fopen(path.c_str(), "wb"), std::fclose);
  if (!f) fail("{}: cannot create: {}", path.string(), std::strerror(errno));
  int error = 0;
  a.save_to([&](const void* data, size_t n) -> size_t {
    if (error == 0 && n > 0 && std::fwrite(data, 1, n, f.get()) != n) error = errno ? errno : EIO;
    return n;
  });
  if (error == 0 && std::fflush(f.get()) != 0) error = errno ? errno : EIO;
  if (std::fclose(f.release()) != 0 && error == 0) error = errno ? errno : EIO;
  if (error != 0) {
    std::error_code ec;
    fs::remove(path, ec);
    fail("{}: cannot write the checkpoint: {} (disk full?); the previous checkpoint is kept", path.string(),
         std::strerror(error));
  }
}

// The files of one checkpoint, into `tmp`. [O(parameters)]
void write_checkpoint_files(const fs::path& tmp, int64_t step, TreeMeshGPT& model, torch::optim::AdamW& opt,
                            const TrainConfig& cfg, int world) {
  {
    torch::serialize::OutputArchive a;
    model->save(a);
    save_archive(a, tmp / "model.pt");
  }
  {
    torch::serialize::OutputArchive a;
    opt.save(a);
    save_archive(a, tmp / "optimizer.pt");
  }
  {
    torch::serialize::OutputArchive a;
    a.write("cpu_rng_state", at::detail::getDefaultCPUGenerator().get_state());
    save_archive(a, tmp / "rng.pt");
  }
  json st;
  st["step"] = step;
  st["samples_per_step"] = cfg.samples_per_step(world);
  st["world"] = world;
  st["seed"] = cfg.seed;
  st["samples_seen"] = step * cfg.samples_per_step(world);
  st["model"] = json::parse(config_to_json(cfg.model));
  write_file_atomic((tmp / "state.json").string(), st.dump(2) + "\n");
  for (auto* f : {"model.pt", "optimizer.pt", "rng.pt"}) fsync_file(tmp / f);
}

}  // namespace

std::string checkpoint_dir_name(int64_t step) { return fmt::format("step-{:08d}", step); }

void save_checkpoint(const fs::path& out, int64_t step, TreeMeshGPT& model, torch::optim::AdamW& opt,
                     const TrainConfig& cfg, int world) {
  const fs::path dir = out / "checkpoints";
  fs::create_directories(dir);
  const fs::path tmp = dir / fmt::format(".tmp-{}-{}", checkpoint_dir_name(step), ::getpid());
  fs::remove_all(tmp);
  fs::create_directories(tmp);
  try {
    write_checkpoint_files(tmp, step, model, opt, cfg, world);
  } catch (...) {
    std::error_code ec;
    fs::remove_all(tmp, ec);  // no half-written folder is left behind
    throw;
  }
  const fs::path final_dir = dir / checkpoint_dir_name(step);
  fs::remove_all(final_dir);
  fs::rename(tmp, final_dir);
  json ptr;
  ptr["step"] = step;
  ptr["dir"] = (fs::path("checkpoints") / checkpoint_dir_name(step)).string();
  write_file_atomic((out / "checkpoint.json").string(), ptr.dump() + "\n");
  // keep the newest `keep_checkpoints` complete folders
  std::vector<fs::path> all;
  for (auto& e : fs::directory_iterator(dir))
    if (e.is_directory() && e.path().filename().string().rfind("step-", 0) == 0) all.push_back(e.path());
  std::sort(all.begin(), all.end());
  for (size_t i = 0; i + size_t(cfg.keep_checkpoints) < all.size(); ++i) fs::remove_all(all[i]);
}

void load_checkpoint(const fs::path& ckpt, TreeMeshGPT& model, torch::optim::AdamW& opt, const TrainConfig& cfg,
                     int world, int64_t& step) {
  json st;
  try {
    st = parse_untrusted_json(read_file((ckpt / "state.json").string()), (ckpt / "state.json").string());
    step = st.at("step").get<int64_t>();
    if (config_from_json(st.at("model").dump(), ckpt.string()) != cfg.model)
      fail("{}: checkpoint model config differs from the run's config", ckpt.string());
    if (st.at("samples_per_step").get<int64_t>() != cfg.samples_per_step(world))
      fail("{}: checkpoint was written with {} samples per step, this run has {} (batch x accumulate x world)",
           ckpt.string(), st.at("samples_per_step").get<int64_t>(), cfg.samples_per_step(world));
  } catch (const json::exception& e) {
    fail("{}/state.json: {}", ckpt.string(), e.what());
  }
  try {
    const torch::Device device = model->dtype_probe().device();  // a checkpoint resumes on any device
    torch::serialize::InputArchive a;
    a.load_from((ckpt / "model.pt").string(), device);
    model->load(a);
    torch::serialize::InputArchive o;
    o.load_from((ckpt / "optimizer.pt").string(), device);
    opt.load(o);
    torch::serialize::InputArchive r;
    r.load_from((ckpt / "rng.pt").string());
    torch::Tensor rng;
    r.read("cpu_rng_state", rng);
    at::Generator gen = at::detail::getDefaultCPUGenerator();
    gen.set_state(rng);
  } catch (const c10::Error& e) {
    fail("{}: cannot load checkpoint: {}", ckpt.string(), e.what_without_backtrace());
  }
}

RunFolderLock::RunFolderLock(const fs::path& out) {
  const std::string path = (out / "train.lock").string();
  fd_ = ::open(path.c_str(), O_RDWR | O_CREAT | O_CLOEXEC | O_NONBLOCK, 0644);
  if (fd_ < 0) fail("{}: cannot open: {}", path, std::strerror(errno));
  if (::flock(fd_, LOCK_EX | LOCK_NB) != 0) {
    const int e = errno;
    char buf[32] = {0};
    const ssize_t n = ::pread(fd_, buf, sizeof buf - 1, 0);
    std::string pid = n > 0 ? std::string(buf, size_t(n)) : "";
    while (!pid.empty() && (pid.back() == '\n' || pid.back() == ' ')) pid.pop_back();
    ::close(fd_);
    fd_ = -1;
    if (e != EWOULDBLOCK) fail("{}: cannot lock: {}", path, std::strerror(e));
    fail("{}: another treemesh train (PID {}) is running in this run folder: wait for it, or stop it first",
         out.string(), pid.empty() ? "unknown" : pid);
  }
  const std::string me = std::to_string(::getpid()) + "\n";
  if (::ftruncate(fd_, 0) != 0 || ::pwrite(fd_, me.data(), me.size(), 0) != ssize_t(me.size()))
    fail("{}: cannot write: {}", path, std::strerror(errno));
}

RunFolderLock::~RunFolderLock() {
  if (fd_ >= 0) ::close(fd_);  // the file stays: removing it would race a run taking it
}

RunFolderLock prepare_run_folder(const fs::path& out, const TrainConfig& cfg) {
  fs::create_directories(out);
  RunFolderLock lock(out);  // before anything is removed or written: a second run changes nothing
  if (fs::exists(out / "checkpoints"))
    for (auto& e : fs::directory_iterator(out / "checkpoints"))
      if (e.path().filename().string().rfind(".tmp-", 0) == 0) fs::remove_all(e.path());
  write_file_atomic((out / "config.json").string(), train_config_to_json(cfg));
  return lock;
}

std::string latest_checkpoint(const std::string& out, int64_t* step) {
  const fs::path p = fs::path(out) / "checkpoint.json";
  if (!fs::exists(p)) return "";
  try {
    auto j = parse_untrusted_json(read_file(p.string()), p.string());
    if (step) *step = j.at("step").get<int64_t>();
    return (fs::path(out) / j.at("dir").get<std::string>()).string();
  } catch (const json::exception& e) {
    fail("{}: {}", p.string(), e.what());
  }
}

}  // namespace treemesh
