// Training loop: resume gives the same loss curve as an uninterrupted run; two processes
// over loopback (c10d Gloo) give the same result as one process with the combined batch;
// config JSON round trip and errors; the learning-rate schedule; checkpoint files.
#include <fcntl.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <csignal>
#include <cstdlib>
#include <filesystem>
#include <fstream>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "core/test_util.hpp"
#include "torch/train_test_util.hpp"
#include "treemesh/error.hpp"
#include "treemesh/mesh/io.hpp"
#include "treemesh/nn/treemeshgpt.hpp"
#include "treemesh/train/distributed.hpp"
#include "treemesh/train/export_weights.hpp"
#include "treemesh/train/trainer.hpp"

namespace treemesh {
namespace {

namespace fs = std::filesystem;

std::string temp_dir(const std::string& name) {
  auto p = fs::temp_directory_path() / ("treemesh_train_" + name + "_" + std::to_string(::getpid()));
  fs::remove_all(p);
  return p.string();
}

std::vector<nlohmann::json> read_log(const std::string& dir) {
  std::ifstream in(dir + "/log.jsonl");
  std::vector<nlohmann::json> out;
  std::string line;
  while (std::getline(in, line)) out.push_back(nlohmann::json::parse(line));
  return out;
}


TEST(TrainLoop, ResumeContinuesTheSameLossCurveBitwise) {
  const TrainConfig c = test::small_train_config();
  test::RunData run(c);
  const std::string straight = temp_dir("straight"), split = temp_dir("split");
  TrainResult a = train_model(c, run.data, straight, false);
  ASSERT_TRUE(a.finished);
  ASSERT_EQ(a.steps.size(), 8u);

  TrainHooks stop;
  stop.stop_after = 3;  // stops between checkpoint intervals: a checkpoint is written at 3
  TrainResult b1 = train_model(c, run.data, split, false, nullptr, stop);
  EXPECT_FALSE(b1.finished);
  EXPECT_EQ(b1.step, 3);
  int64_t at = 0;
  EXPECT_FALSE(latest_checkpoint(split, &at).empty());
  EXPECT_EQ(at, 3);
  TrainResult b2 = train_model(c, run.data, split, true);
  ASSERT_TRUE(b2.finished);
  ASSERT_EQ(b1.steps.size() + b2.steps.size(), 8u);
  for (size_t i = 0; i < 8; ++i) {
    const StepRecord& r = i < 3 ? b1.steps[i] : b2.steps[i - 3];
    EXPECT_EQ(r.step, a.steps[i].step);
    EXPECT_EQ(r.loss, a.steps[i].loss) << "step " << i + 1;  // bitwise: same ops, same data
    EXPECT_EQ(r.grad_norm, a.steps[i].grad_norm) << "step " << i + 1;
    EXPECT_EQ(r.lr, a.steps[i].lr);
  }
  // The run folder's log reads like one uninterrupted run.
  auto la = read_log(straight), lb = read_log(split);
  ASSERT_EQ(la.size(), lb.size());
  for (size_t i = 0; i < la.size(); ++i) {
    EXPECT_EQ(la[i]["type"], lb[i]["type"]);
    EXPECT_EQ(la[i]["step"], lb[i]["step"]);
    EXPECT_EQ(la[i]["loss"], lb[i]["loss"]);
  }
  EXPECT_EQ(a.vals.size(), 2u);
  EXPECT_TRUE(fs::exists(straight + "/loss.svg"));
  EXPECT_TRUE(fs::exists(straight + "/config.json"));
  // keep_checkpoints = 2: only the newest two folders remain
  int n = 0;
  for (auto& e : fs::directory_iterator(straight + "/checkpoints")) n += e.is_directory();
  EXPECT_EQ(n, 2);
  fs::remove_all(straight);
  fs::remove_all(split);
}

// init_weights: a fresh run starts from an exported model (one step at a vanishing learning
// rate leaves the weights where the file put them, far from a fresh initialisation); a file
// of another config is refused naming it.
TEST(TrainLoop, InitWeightsStartsFromTheFile) {
  TrainConfig c = test::small_train_config();
  c.steps = 4;
  test::RunData run(c);
  const std::string a = temp_dir("init_a"), b = temp_dir("init_b");
  train_model(c, run.data, a, false);
  TreeMeshGPT trained = load_checkpoint_model(latest_checkpoint(a), c.model);
  const std::string weights = a + "/trained.tmw";
  export_weights(*trained, weights, "fp32");

  TrainConfig w = c;
  w.init_weights = weights;
  w.steps = 1, w.warmup = 0, w.lr = 1e-12, w.min_lr = 0, w.checkpoint_every = 1, w.val_samples = 0;
  w.seed = 99;  // another seed: a fresh init would differ
  train_model(w, run.data, b, false);
  TreeMeshGPT started = load_checkpoint_model(latest_checkpoint(b), c.model);
  torch::manual_seed(99);
  TreeMeshGPT fresh(c.model);
  auto want = trained->named_parameters(true), fresh_p = fresh->named_parameters(true);
  double worst = 0, fresh_diff = 0;
  for (auto& p : started->named_parameters(true)) {
    worst = std::max(worst, (p.value() - want[p.key()]).abs().max().item<double>());
    fresh_diff = std::max(fresh_diff, (p.value() - fresh_p[p.key()]).abs().max().item<double>());
  }
  EXPECT_LT(worst, 1e-6);
  EXPECT_GT(fresh_diff, 1e-2);

  // fewer latent queries: the run starts from the file's first M learned queries
  TrainConfig fewer = w;
  fewer.model.latent_queries = 16;
  const std::string d = temp_dir("init_d");
  train_model(fewer, run.data, d, false);
  TreeMeshGPT cut = load_checkpoint_model(latest_checkpoint(d), fewer.model);
  EXPECT_LT((cut->pc_encoder->Q - want["pc_encoder.Q"].narrow(0, 0, 16)).abs().max().item<double>(), 1e-6);
  EXPECT_LT((cut->decoder->final_norm->gamma - want["decoder.final_norm.gamma"]).abs().max().item<double>(), 1e-6);
  fs::remove_all(d);
  TrainConfig more = w;
  more.model.latent_queries = 64;  // more than the file has: refused
  EXPECT_THROW(train_model(more, run.data, temp_dir("init_e"), false), Error);
  fs::remove_all(temp_dir("init_e"));

  TrainConfig other = w;
  other.model.width = 96;
  try {
    train_model(other, run.data, temp_dir("init_c"), false);
    FAIL() << "expected an error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find(weights), std::string::npos) << e.what();
  }
  fs::remove_all(a);
  fs::remove_all(b);
  fs::remove_all(temp_dir("init_c"));
}

// Bucketing regroups a step's samples by length: the step's gradient, and so the weights
// after it, stay the same up to rounding; the split attention matches the masked square.
TEST(TrainLoop, BucketingAndSplitAttentionKeepTheSteps) {
  TrainConfig c = test::small_train_config();
  c.steps = 2, c.batch = 2, c.accumulate = 2, c.val_every = 2, c.checkpoint_every = 2, c.val_samples = 3;
  c.precision = "fp32";  // fp32: differences are rounding only
  c.bucket_steps = 1;  // sorted within each step only: every step keeps its samples
  test::RunData run(c);
  std::vector<TrainResult> r;
  std::vector<std::string> dirs;
  for (auto [bucket, attention] : {std::pair{false, "full"}, std::pair{true, "full"}, std::pair{true, "split"}}) {
    TrainConfig v = c;
    v.bucket = bucket, v.attention = attention;
    dirs.push_back(temp_dir(std::string("bucket_") + (bucket ? "on_" : "off_") + attention));
    r.push_back(train_model(v, run.data, dirs.back(), false));
  }
  for (size_t i = 1; i < r.size(); ++i)
    for (size_t s = 0; s < 2; ++s) EXPECT_NEAR(r[i].steps[s].loss, r[0].steps[s].loss, 1e-4) << i << " step " << s;
  // padding shrinks when a step's samples are sorted into micro-batches by length
  EXPECT_LE(r[1].steps[0].padded_tokens, r[0].steps[0].padded_tokens);
  EXPECT_EQ(r[1].steps[0].tokens, r[0].steps[0].tokens);
  // the validation signals: finite, and the kinds' NLLs are real per-position values
  ASSERT_EQ(r[2].vals.size(), 1u);
  const ValRecord& v = r[2].vals[0];
  for (double x : {v.nll_copy, v.nll_new, v.nll_stop, v.gain_other_cloud, v.gain_zero_latents})
    EXPECT_TRUE(std::isfinite(x));
  EXPECT_GT(v.nll_new, 0.0);
  auto log = read_log(dirs[2]);
  bool logged = false;
  for (auto& j : log)
    if (j["type"] == "val") logged = j.contains("gain_other_cloud") && j.contains("nll_copy");
  EXPECT_TRUE(logged);
  std::ifstream svg(dirs[2] + "/loss.svg");
  std::string text((std::istreambuf_iterator<char>(svg)), std::istreambuf_iterator<char>());
  EXPECT_NE(text.find("point-cloud gain"), std::string::npos);
  for (auto& d : dirs) fs::remove_all(d);
}

// Bucketing across steps (windows of 3 steps sorted by length together): a run resumed in
// the middle of a window repeats the uninterrupted run's losses exactly.
TEST(TrainLoop, BucketWindowsResumeExactly) {
  TrainConfig c = test::small_train_config();
  c.steps = 5, c.batch = 2, c.accumulate = 1, c.bucket_steps = 3, c.checkpoint_every = 100, c.val_samples = 0;
  test::RunData run(c);
  const std::string straight = temp_dir("window_straight"), split = temp_dir("window_split");
  TrainResult a = train_model(c, run.data, straight, false);
  TrainHooks stop;
  stop.stop_after = 2;  // inside the first window
  train_model(c, run.data, split, false, nullptr, stop);
  TrainResult b = train_model(c, run.data, split, true);
  ASSERT_EQ(a.steps.size(), 5u);
  ASSERT_EQ(b.steps.size(), 3u);
  for (size_t i = 0; i < 3; ++i) EXPECT_EQ(a.steps[i + 2].loss, b.steps[i].loss) << "step " << i + 3;
  fs::remove_all(straight);
  fs::remove_all(split);
}

TEST(TrainLoop, ResumeRefusesAMismatchedCheckpoint) {
  TrainConfig c = test::small_train_config();
  c.steps = 2;
  test::RunData run(c);
  const std::string dir = temp_dir("mismatch");
  train_model(c, run.data, dir, false);
  TrainConfig other = c;
  other.model.width = 96;
  other.steps = 4;
  try {
    train_model(other, run.data, dir, true);
    FAIL() << "expected an error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("model config differs"), std::string::npos) << e.what();
  }
  other = c;
  other.accumulate = 3;
  other.steps = 4;
  EXPECT_THROW(train_model(other, run.data, dir, true), Error);
  // a corrupt model file is one Error naming the checkpoint
  std::string ck = latest_checkpoint(dir);
  write_file_atomic(ck + "/model.pt", "garbage");
  c.steps = 4;
  try {
    train_model(c, run.data, dir, true);
    FAIL() << "expected an error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("cannot load checkpoint"), std::string::npos) << e.what();
  }
  fs::remove_all(dir);
}

// Waits up to `seconds` for a child; one that is still running then is killed (and reaped)
// so that a hung run fails the test instead of hanging the suite. True if it exited by itself.
bool wait_or_kill(pid_t pid, int seconds, int* status) {
  for (int i = 0; i < seconds * 10; ++i) {
    if (::waitpid(pid, status, WNOHANG) == pid) return true;
    ::usleep(100000);
  }
  ::kill(pid, SIGKILL);
  ::waitpid(pid, status, 0);
  return false;
}

constexpr int kCliSeconds = 300;  // a few training steps of a tiny model take seconds

// Runs the CLI with extra environment variables; returns its exit status (-1: killed after
// kCliSeconds, or not a normal exit).
int run_cli(const std::vector<std::string>& args, const std::vector<std::string>& env, pid_t* pid_out = nullptr) {
  pid_t pid = ::fork();
  if (pid == 0) {
    for (auto& e : env) ::putenv(const_cast<char*>(e.c_str()));
    std::vector<char*> argv;
    std::string cli = treemesh::test::cli();
    argv.push_back(cli.data());
    for (auto& a : args) argv.push_back(const_cast<char*>(a.c_str()));
    argv.push_back(nullptr);
    int fd = ::open("/dev/null", 1);
    ::dup2(fd, 2);
    ::execv(cli.c_str(), argv.data());
    ::_exit(127);
  }
  if (pid_out) {
    *pid_out = pid;
    return 0;
  }
  int st = 0;
  if (!wait_or_kill(pid, kCliSeconds, &st)) return -1;
  return WIFEXITED(st) ? WEXITSTATUS(st) : -1;
}

// Ctrl-C on one rank only: every rank stops after the same step (the request travels with
// the step's all-reduce), rank 0 checkpoints there, and nobody hangs in a collective.
TEST(TrainLoop, AStopOnOneRankStopsEveryRankAtTheSameStep) {
  if (!distributed_available()) GTEST_SKIP() << "built without Gloo headers (libgloo-dev)";
  TrainConfig c = test::small_train_config();
  c.steps = 5000, c.checkpoint_every = 10000, c.val_every = 10000;
  const std::string cfg_path = temp_dir("stop_cfg") + ".json";
  write_file_atomic(cfg_path, train_config_to_json(c));
  const std::string multi = temp_dir("stop_multi");
  const std::string port = "MASTER_PORT=" + std::to_string(29500 + (::getpid() + 7) % 20000);
  pid_t p0 = 0, p1 = 0;
  run_cli({"train", "--config", cfg_path, "--batch", "1", "--out", multi, "-q"},
          {"RANK=0", "WORLD_SIZE=2", "MASTER_ADDR=127.0.0.1", port}, &p0);
  run_cli({"train", "--config", cfg_path, "--batch", "1", "--out", multi + "_rank1", "-q"},
          {"RANK=1", "WORLD_SIZE=2", "MASTER_ADDR=127.0.0.1", port}, &p1);
  bool started = false;
  for (int i = 0; i < 1200 && !started; ++i) {  // until rank 0 has logged 3 steps
    started = fs::exists(multi + "/log.jsonl") && read_log(multi).size() >= 3;
    if (!started) ::usleep(100000);
  }
  int s0 = 0, s1 = 0;
  if (!started) {
    wait_or_kill(p0, 0, &s0), wait_or_kill(p1, 0, &s1);
    FAIL() << "the two ranks did not start training";
  }
  ::kill(p1, SIGINT);
  const bool done1 = wait_or_kill(p1, 120, &s1), done0 = wait_or_kill(p0, 120, &s0);
  if (!done0 || !done1) FAIL() << "a rank kept running after the other was interrupted";
  // The interrupted rank says so (130, as Ctrl-C); the rank it stopped ends normally.
  EXPECT_TRUE(WIFEXITED(s0) && WEXITSTATUS(s0) == 0);
  EXPECT_TRUE(WIFEXITED(s1) && WEXITSTATUS(s1) == 130) << WEXITSTATUS(s1);
  const int64_t logged = int64_t(read_log(multi).size());
  EXPECT_LT(logged, c.steps);
  int64_t at = 0;
  EXPECT_FALSE(latest_checkpoint(multi, &at).empty());
  EXPECT_EQ(at, logged);  // the checkpoint is of the last step every rank did
  fs::remove_all(multi);
  fs::remove_all(multi + "_rank1");
  fs::remove(cfg_path);
}

// Relative --files are stored absolute, so --resume works from another folder; SIGTERM
// stops a one-process run with 143 (a checkpoint is written; --resume continues).
TEST(TrainLoop, RelativePathsResumeFromAnywhereAndSigtermExits143) {
  TrainConfig c = test::small_train_config();
  c.files.clear();
  c.steps = 2;
  const std::string dir = temp_dir("relative");
  fs::create_directories(dir + "/meshes");
  std::string files;
  for (const std::string& f : test::real_game_meshes()) {
    fs::copy_file(f, dir + "/meshes/" + fs::path(f).filename().string());
    files += " meshes/" + fs::path(f).filename().string();
  }
  write_file_atomic(dir + "/cfg.json", train_config_to_json(c));
  std::string out;
  ASSERT_EQ(test::run("cd " + dir + " && " + treemesh::test::cli() + " train --config cfg.json --files" + files +
                          " --out run -q 2>&1",
                      &out),
            0)
      << out;
  const auto stored = nlohmann::json::parse(read_file(dir + "/run/config.json"));
  for (const auto& f : stored.at("files")) EXPECT_TRUE(fs::path(f.get<std::string>()).is_absolute()) << f;
  ASSERT_EQ(test::run("cd / && " + treemesh::test::cli() + " train --resume --out " + dir + "/run --steps 4 -q 2>&1",
                      &out),
            0)
      << out;
  int64_t last_step = 0;
  for (const auto& j : read_log(dir + "/run")) last_step = std::max(last_step, j.value("step", int64_t{0}));
  EXPECT_EQ(last_step, 4);
  // SIGTERM in the middle of a long run.
  c.steps = 100000, c.checkpoint_every = 100000, c.val_every = 100000;
  c.files = test::real_game_meshes();
  write_file_atomic(dir + "/long.json", train_config_to_json(c));
  pid_t pid = 0;
  run_cli({"train", "--config", dir + "/long.json", "--out", dir + "/long", "-q"}, {}, &pid);
  for (int i = 0; i < 1200 && !(fs::exists(dir + "/long/log.jsonl") && read_log(dir + "/long").size() >= 2); ++i)
    ::usleep(100000);
  ::kill(pid, SIGTERM);
  int st = 0;
  ASSERT_TRUE(wait_or_kill(pid, 120, &st));
  EXPECT_TRUE(WIFEXITED(st) && WEXITSTATUS(st) == 143) << st;
  EXPECT_FALSE(latest_checkpoint(dir + "/long").empty());
  fs::remove_all(dir);
}

// Two `train`s on one run folder: the second is refused by the folder's lock (exit 1, one
// line naming the first's PID) before it changes anything, config.json included, and so is a
// --resume of the running folder; once the first is gone, so is its lock. Before, the second
// run overwrote config.json and both appended to log.jsonl and wrote checkpoints.
TEST(TrainLoop, ASecondTrainOnOneRunFolderIsRefusedWithTheFirstsPid) {
  TrainConfig c = test::small_train_config();
  c.steps = 100000, c.checkpoint_every = 100000, c.val_every = 100000;
  const std::string dir = temp_dir("two_writers"), cli = treemesh::test::cli();
  fs::create_directories(dir);
  write_file_atomic(dir + "/long.json", train_config_to_json(c));
  c.steps = 3;
  write_file_atomic(dir + "/short.json", train_config_to_json(c));
  pid_t pid = 0;
  run_cli({"train", "--config", dir + "/long.json", "--out", dir + "/run", "-q"}, {}, &pid);
  for (int i = 0; i < 1200 && !(fs::exists(dir + "/run/log.jsonl") && !read_log(dir + "/run").empty()); ++i)
    ::usleep(100000);
  ASSERT_TRUE(fs::exists(dir + "/run/log.jsonl"));
  const std::string config = read_file(dir + "/run/config.json");
  for (const std::string& second : {" train --config " + dir + "/short.json --out " + dir + "/run -q 2>&1",
                                   " train --resume --out " + dir + "/run -q 2>&1"}) {
    std::string out;
    EXPECT_EQ(test::run(cli + second, &out), 1) << out;
    EXPECT_NE(out.find("another treemesh train (PID " + std::to_string(pid) + ") is running"), std::string::npos)
        << out;
    EXPECT_EQ(std::count(out.begin(), out.end(), '\n'), 1) << out;
    EXPECT_EQ(read_file(dir + "/run/config.json"), config);
  }
  ::kill(pid, SIGTERM);
  int st = 0;
  ASSERT_TRUE(wait_or_kill(pid, 120, &st));
  EXPECT_TRUE(WIFEXITED(st) && WEXITSTATUS(st) == 143) << st;
  int64_t last = 0;
  for (const auto& j : read_log(dir + "/run")) last = std::max(last, j.value("step", int64_t{0}));
  std::string out;
  EXPECT_EQ(test::run(cli + " train --resume --out " + dir + "/run --steps " + std::to_string(last + 1) + " -q 2>&1",
                      &out),
            0)
      << out;
  fs::remove_all(dir);
}

// A corrupt record (one flipped byte in a shard) stops `train` with the shard, offset and
// sample named; it used to be skipped silently (exit 0, another loss).
TEST(TrainLoop, ACorruptRecordStopsTraining) {
  const std::string dir = temp_dir("corrupt_record"), cli = treemesh::test::cli();
  std::string out;
  ASSERT_EQ(test::run(cli + " dataset build " + test::fixtures_dir() + "/dataset/corpus/gamepack -o " + dir +
                          "/data -q 2>&1",
                      &out),
            0)
      << out;
  const auto manifest = nlohmann::json::parse(read_file(dir + "/data/manifest.json"));
  for (const auto& smp : manifest.at("samples")) {  // every record: whichever the run draws first
    std::fstream f(dir + "/data/" + smp.at("shard").get<std::string>(), std::ios::in | std::ios::out | std::ios::binary);
    f.seekp(smp.at("offset").get<int64_t>() + 30);
    f.put('\x5a');
  }
  TrainConfig c = test::small_train_config();
  c.files.clear();
  c.steps = 2, c.val_samples = 0;
  write_file_atomic(dir + "/cfg.json", train_config_to_json(c));
  EXPECT_EQ(test::run(cli + " train --config " + dir + "/cfg.json --data " + dir + "/data --out " + dir + "/run -q 2>&1",
                      &out),
            1)
      << out;
  EXPECT_NE(out.find("checksum differs from the manifest (corrupt shard)"), std::string::npos) << out;
  fs::remove_all(dir);
}

// A full disk while writing a checkpoint (made here with a file-size limit, SIGXFSZ ignored,
// so writes fail as on a full disk): one line and exit 1, not an abort from LibTorch's zip
// writer; no half-written checkpoint folder; the previous checkpoint resumes.
TEST(TrainLoop, AFullDiskIsAnErrorAndThePreviousCheckpointResumes) {
  TrainConfig c = test::small_train_config();
  c.steps = 2, c.checkpoint_every = 2, c.val_every = 100;
  const std::string dir = temp_dir("full_disk");
  fs::create_directories(dir);
  write_file_atomic(dir + "/cfg.json", train_config_to_json(c));
  const std::string cli = treemesh::test::cli();
  std::string out;
  ASSERT_EQ(test::run(cli + " train --config " + dir + "/cfg.json --out " + dir + "/run -q 2>&1", &out), 0) << out;
  const std::string limited = "trap '' XFSZ; ulimit -f 64; ";
  EXPECT_EQ(test::run(limited + cli + " train --resume --out " + dir + "/run --steps 4 -q 2>&1", &out), 1) << out;
  EXPECT_NE(out.find("treemesh: error: "), std::string::npos) << out;
  EXPECT_NE(out.find("cannot write the checkpoint"), std::string::npos) << out;
  EXPECT_EQ(out.find("terminate called"), std::string::npos) << out;
  for (auto& e : fs::directory_iterator(dir + "/run/checkpoints"))
    EXPECT_NE(e.path().filename().string().rfind(".tmp-", 0), 0u) << e.path();
  int64_t at = 0;
  latest_checkpoint(dir + "/run", &at);
  EXPECT_EQ(at, 2);
  ASSERT_EQ(test::run(cli + " train --resume --out " + dir + "/run --steps 4 -q 2>&1", &out), 0) << out;
  latest_checkpoint(dir + "/run", &at);
  EXPECT_EQ(at, 4);
  fs::remove_all(dir);
}

TEST(TrainLoop, TwoProcessesMatchOneProcessWithTheCombinedBatch) {
  if (!distributed_available()) GTEST_SKIP() << "built without Gloo headers (libgloo-dev)";
  TrainConfig c = test::small_train_config();
  c.steps = 4, c.checkpoint_every = 4, c.val_every = 2;
  const std::string cfg_path = temp_dir("dist_cfg") + ".json";
  {
    TrainConfig one = c;
    one.batch = 2;  // the combined batch of two ranks with batch 1
    one.bucket_steps = 1;  // bucketing across steps regroups samples (ranks each bucket their own)
    write_file_atomic(cfg_path, train_config_to_json(one));
  }
  const std::string single = temp_dir("single"), multi = temp_dir("multi");
  ASSERT_EQ(run_cli({"train", "--config", cfg_path, "--out", single, "-q"}, {}), 0);
  const std::string port = "MASTER_PORT=" + std::to_string(29500 + ::getpid() % 20000);
  pid_t p0 = 0, p1 = 0;
  run_cli({"train", "--config", cfg_path, "--batch", "1", "--out", multi, "-q"},
          {"RANK=0", "WORLD_SIZE=2", "MASTER_ADDR=127.0.0.1", port}, &p0);
  run_cli({"train", "--config", cfg_path, "--batch", "1", "--out", multi + "_rank1", "-q"},
          {"RANK=1", "WORLD_SIZE=2", "MASTER_ADDR=127.0.0.1", port}, &p1);
  int s0 = 0, s1 = 0;
  const bool done0 = wait_or_kill(p0, kCliSeconds, &s0), done1 = wait_or_kill(p1, kCliSeconds, &s1);
  ASSERT_TRUE(done0 && done1) << "a rank ran past " << kCliSeconds << " s and was killed";
  ASSERT_TRUE(WIFEXITED(s0) && WEXITSTATUS(s0) == 0);
  ASSERT_TRUE(WIFEXITED(s1) && WEXITSTATUS(s1) == 0);
  auto a = read_log(single), b = read_log(multi);
  ASSERT_EQ(a.size(), b.size());
  ASSERT_EQ(a.size(), 6u);  // 4 train + 2 val lines
  for (size_t i = 0; i < a.size(); ++i) {
    EXPECT_EQ(a[i]["type"], b[i]["type"]);
    if (a[i]["type"] == "train") { EXPECT_EQ(a[i]["tokens"], b[i]["tokens"]); }
    // float sums in another order: equal to rounding, not bitwise
    EXPECT_NEAR(a[i]["loss"].get<double>(), b[i]["loss"].get<double>(), 2e-3) << "line " << i;
  }
  EXPECT_FALSE(fs::exists(multi + "_rank1/log.jsonl"));  // only rank 0 writes the run folder
  fs::remove_all(single);
  fs::remove_all(multi);
  fs::remove_all(multi + "_rank1");
  fs::remove(cfg_path);
}

TEST(TrainConfigJson, RoundTripAndErrors) {
  TrainConfig c = test::small_train_config();
  c.schedule = "constant";
  TrainConfig d = train_config_from_json(train_config_to_json(c), "x");
  EXPECT_EQ(train_config_to_json(d), train_config_to_json(c));
  EXPECT_EQ(d.model, c.model);
  auto msg = [](const std::string& json) {
    try {
      train_config_from_json(json, "cfg.json");
    } catch (const Error& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  EXPECT_EQ(msg("{\"stepz\": 3}"), "cfg.json: train config: unknown setting 'stepz'");
  EXPECT_EQ(msg("{\"steps\": \"many\"}"), "cfg.json: train config: 'steps' must be an integer");
  EXPECT_NE(msg("not json").find("not valid JSON"), std::string::npos);
  EXPECT_NE(msg("{\"preset\": \"huge\"}").find("unknown model preset"), std::string::npos);
  TrainConfig p = train_config_from_json("{\"preset\": \"tiny\", \"model\": {\"depth\": 3}}", "x");
  EXPECT_EQ(p.model.width, model_preset("tiny").width);
  EXPECT_EQ(p.model.depth, 3);
  TrainConfig bad = c;
  bad.lr = 0;
  EXPECT_THROW(validate(bad), Error);
}

TEST(TrainSynth, AloneOrMixedTheRunSaysWhatItDraws) {
  TrainConfig c = train_config_from_json("{\"synth\": \"box,torus\", \"synth_weight\": 0.25}", "x");
  EXPECT_EQ(c.synth, "box,torus");
  EXPECT_EQ(train_config_from_json(train_config_to_json(c), "x").synth_weight, 0.25);
  validate(c);
  c.synth = "box,sphere";
  try {
    validate(c);
    FAIL() << "no error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("unknown family 'sphere'"), std::string::npos) << e.what();
  }
  c.synth = "box", c.synth_weight = 1;
  EXPECT_THROW(validate(c), Error);

  // Two short runs through the CLI: synthetic meshes alone (held-out validation), and mixed
  // with three mesh files at a quarter of each epoch.
  const std::string alone = temp_dir("synth_alone"), mixed = temp_dir("synth_mixed");
  std::string out;
  ASSERT_EQ(test::run(treemesh::test::cli() + " train --synth box,pyramid --preset tiny --precision fp32 --steps 2 " +
                          "--val-every 2 --val-samples 2 --out " + alone + " -q",
                      &out), 0) << out;
  EXPECT_NE(out.find("1000000 synthetic training meshes (2 families, seeds from 0), 2 held-out validation meshes"),
            std::string::npos) << out;
  std::string files;
  for (auto& f : test::real_game_meshes()) files += " " + f;
  ASSERT_EQ(test::run(treemesh::test::cli() + " train --files" + files + " --synth voxels --synth-weight 0.25 " +
                          "--preset tiny --precision fp32 --steps 2 --val-every 2 --val-samples 1 --out " + mixed + " -q",
                      &out), 0) << out;
  EXPECT_NE(out.find("+ 1 synthetic training meshes (1 family): 25% of each epoch"), std::string::npos) << out;
  const nlohmann::json saved = nlohmann::json::parse(read_file(mixed + "/config.json"));
  EXPECT_EQ(saved["synth"], "voxels");
  EXPECT_EQ(saved["synth_weight"], 0.25);
  fs::remove_all(alone);
  fs::remove_all(mixed);
}

TEST(TrainSchedule, WarmupThenCosine) {
  TrainConfig c;
  c.lr = 1e-3, c.min_lr = 1e-4, c.warmup = 10, c.steps = 110;
  EXPECT_DOUBLE_EQ(learning_rate(c, 0), 1e-4);
  EXPECT_DOUBLE_EQ(learning_rate(c, 9), 1e-3);
  EXPECT_NEAR(learning_rate(c, 60), 0.5 * (1e-3 + 1e-4), 1e-12);
  EXPECT_NEAR(learning_rate(c, 110), 1e-4, 1e-12);
  c.schedule = "constant";
  EXPECT_DOUBLE_EQ(learning_rate(c, 100), 1e-3);
}

}  // namespace
}  // namespace treemesh
