// dataset build / merge / stats / reader on the fixture corpus (tests/fixtures/dataset,
// made by make_corpus.py): one mesh per rejection path, a held-out eval package, a shard
// build merged back, a resumed build, and corrupt shards.
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>

#include "treemesh/data/build.hpp"
#include "treemesh/data/dataset.hpp"
#include "treemesh/data/stats.hpp"
#include "treemesh/error.hpp"
#include "treemesh/mesh/io.hpp"
#include "treemesh/mesh/quantize.hpp"
#include "treemesh/token/tree_sequence.hpp"
#include "test_util.hpp"

namespace fs = std::filesystem;

namespace treemesh {
namespace {

std::string corpus(const char* pkg) { return treemesh::test::fixtures_dir() + "/dataset/corpus/" + pkg; }

fs::path temp_dir(const std::string& name) {
  fs::path p = fs::temp_directory_path() / ("treemesh_data_build_" + name + "_" + std::to_string(getpid()));
  fs::remove_all(p);
  return p;
}

BuildOptions fixture_options(const fs::path& out) {
  BuildOptions o;
  o.inputs = {corpus("gamepack"), corpus("evalpack")};
  o.output = out.string();
  o.max_faces = 1000;
  o.val_permille = 500;  // few families: send about half to val so both splits occur
  o.samples_per_shard = 3;
  o.min_faces = 50;
  o.drop_nonmanifold = 0;  // the repair has its own test below
  o.progress = false;
  return o;
}

std::string name_of(const std::string& path) { return fs::path(path).filename().string(); }

std::string slurp(const fs::path& p) { return read_file(p.string()); }

class DatasetBuild : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new fs::path(temp_dir("oneshot"));
    summary_ = new BuildSummary(build_dataset(fixture_options(*dir_)));
  }
  static void TearDownTestSuite() {
    fs::remove_all(*dir_);
    delete dir_;
    delete summary_;
  }
  static fs::path* dir_;
  static BuildSummary* summary_;
};
fs::path* DatasetBuild::dir_ = nullptr;
BuildSummary* DatasetBuild::summary_ = nullptr;

TEST_F(DatasetBuild, CountsAndRejectionReasons) {
  EXPECT_EQ(summary_->files, 16);
  EXPECT_EQ(summary_->kept, 8);
  const std::map<std::string, int64_t> want = {
      {"duplicate", 1},     {"near-duplicate", 1},           {"non-manifold", 1},
      {"too few faces", 1}, {"too many faces", 1},           {"unreadable", 1},
      {"projection: tiny view", 1}, {"projection: several clusters", 1}};
  EXPECT_EQ(summary_->rejected, want);
  Dataset d = Dataset::open(dir_->string());
  std::map<std::string, std::string> reason;
  for (auto& r : d.manifest().at("rejected")) reason[name_of(r.at("path"))] = r.at("reason");
  EXPECT_EQ(reason["ball_copy.ply"], "duplicate");       // same ball, other order and format
  EXPECT_EQ(reason["rock_b.obj"], "near-duplicate");     // jittered copy of rock_a.g3d
  EXPECT_EQ(reason["finned_ball.obj"], "non-manifold");  // three faces on an edge
  EXPECT_EQ(reason["tetra.obj"], "too few faces");
  EXPECT_EQ(reason["big_ball.obj"], "too many faces");
  EXPECT_EQ(reason["broken.pmd"], "unreadable");
  EXPECT_EQ(reason["floor_tile.obj"], "projection: tiny view");
  EXPECT_EQ(reason["two_balls.obj"], "projection: several clusters");
}

TEST_F(DatasetBuild, SplitsLicencesAndSamplesLoad) {
  Dataset d = Dataset::open(dir_->string());
  ASSERT_EQ(d.size(), 8);
  EXPECT_EQ(d.bits(), 7);
  std::map<std::string, std::string> split_of_family, licence;
  for (auto& s : d.samples()) {
    SCOPED_TRACE(s.path);
    const bool from_eval = s.path.find("evalpack/") == 0;
    EXPECT_EQ(s.split == "eval", from_eval);
    EXPECT_TRUE(s.split == "train" || s.split == "val" || s.split == "eval");
    auto [it, inserted] = split_of_family.emplace(s.family, s.split);
    EXPECT_EQ(it->second, s.split) << "family in two splits";
    licence[name_of(s.path)] = s.license;
    SampleMeshes m = d.load(s.index);
    EXPECT_EQ(int64_t(m.quant.F.size()), s.faces);
    EXPECT_EQ(int64_t(m.quant.V.size()), s.vertices);
    Traversal t = encode_traversal(m.quant);
    EXPECT_EQ(int64_t(t.components.size()), s.components);
    EXPECT_EQ(2 * s.faces + 4 * s.components + 1, s.sequence_length);
    // the 16-bit mesh has the same faces and re-quantizes to the stored 7-bit vertices
    EXPECT_EQ(m.fine.F, m.quant.F);
    Mesh f = d.load_float(s.index);
    for (size_t v = 0; v < f.V.size(); ++v)
      for (int k = 0; k < 3; ++k) ASSERT_EQ(quantize_coord(f.V[v][k], 7), m.quant.V[v][k]);
  }
  // Every kept sample with the licence of its package's copyright file: gamepack's "Files: *"
  // stanza, its per-file "models/props/*" stanza, and evalpack's.
  const std::map<std::string, std::string> want_licence = {
      {"ball.obj", "CC0-1.0"},   {"donut.spm", "CC0-1.0"},        {"rock_a.g3d", "CC0-1.0"},
      {"rock_c.obj", "CC0-1.0"}, {"twisted_ring.obj", "CC0-1.0"}, {"ring.pmd", "CC-BY-SA-3.0"},
      {"lamp.obj", "LGPL-3"},    {"stool.obj", "LGPL-3"}};
  EXPECT_EQ(licence, want_licence);
  EXPECT_EQ(d.split("eval").size(), 2u);
  EXPECT_FALSE(d.split("train").empty());
  EXPECT_FALSE(d.split("val").empty());
  EXPECT_EQ(d.split("train").size() + d.split("val").size() + d.split("eval").size(), 8u);
  // re-oriented faces of twisted_ring are recorded
  bool found = false;
  for (auto& s : d.manifest().at("samples"))
    if (name_of(s.at("path")) == "twisted_ring.obj") found = s.value("reoriented_faces", 0) > 0;
  EXPECT_TRUE(found);
  const std::string attribution = slurp(*dir_ / "ATTRIBUTION");
  EXPECT_NE(attribution.find("Package: gamepack"), std::string::npos);
  EXPECT_NE(attribution.find("CC-BY-SA-3.0 (1)"), std::string::npos);
  EXPECT_NE(attribution.find("2024 Prop Artist"), std::string::npos);
}

TEST_F(DatasetBuild, RebuildIsIdentical) {
  fs::path again = temp_dir("again");
  BuildOptions o = fixture_options(again);
  o.threads = 1;  // a different thread count must not change anything
  build_dataset(o);
  EXPECT_EQ(slurp(again / "manifest.json"), slurp(*dir_ / "manifest.json"));
  for (auto& e : fs::directory_iterator(*dir_))
    if (e.path().extension() == ".tmds") { EXPECT_EQ(slurp(e.path()), slurp(again / e.path().filename())); }
  fs::remove_all(again);
}

TEST_F(DatasetBuild, ShardsMergedEqualOneShot) {
  fs::path s0 = temp_dir("s0"), s1 = temp_dir("s1"), merged = temp_dir("merged");
  for (int i = 0; i < 2; ++i) {
    BuildOptions o = fixture_options(i == 0 ? s0 : s1);
    o.shard_index = i;
    o.shard_count = 2;
    build_dataset(o);
  }
  EXPECT_TRUE(Dataset::open(s0.string()).is_shard());
  EXPECT_GT(Dataset::open(s0.string()).size(), 0);
  BuildSummary m = merge_datasets({s0.string(), s1.string()}, merged.string(), false);
  EXPECT_EQ(m.kept, summary_->kept);
  EXPECT_EQ(m.rejected, summary_->rejected);
  auto a = nlohmann::json::parse(slurp(merged / "manifest.json"));
  auto b = nlohmann::json::parse(slurp(*dir_ / "manifest.json"));
  EXPECT_EQ(a.at("samples"), b.at("samples"));
  EXPECT_EQ(a.at("rejected"), b.at("rejected"));
  EXPECT_EQ(a.at("split_counts"), b.at("split_counts"));
  for (auto& e : fs::directory_iterator(*dir_))
    if (e.path().extension() == ".tmds") { EXPECT_EQ(slurp(e.path()), slurp(merged / e.path().filename())); }
  EXPECT_EQ(slurp(merged / "ATTRIBUTION"), slurp(*dir_ / "ATTRIBUTION"));
  for (auto& p : {s0, s1, merged}) fs::remove_all(p);
}

TEST_F(DatasetBuild, ResumesFromATornJournal) {
  fs::path dir = temp_dir("resume");
  build_dataset(fixture_options(dir));
  const fs::path journal = dir / ".work" / "journal.bin";
  const auto full = fs::file_size(journal);
  fs::resize_file(journal, full / 2 + 3);  // as if killed mid-write
  fs::remove(dir / "manifest.json");
  build_dataset(fixture_options(dir));
  EXPECT_EQ(slurp(dir / "manifest.json"), slurp(*dir_ / "manifest.json"));
  EXPECT_EQ(fs::file_size(journal), full);
  fs::remove_all(dir);
}

TEST_F(DatasetBuild, StatsTextAndSvg) {
  Dataset d = Dataset::open(dir_->string());
  std::string text = dataset_stats_text(d);
  EXPECT_NE(text.find("8 meshes, 7 bits"), std::string::npos) << text;
  EXPECT_NE(text.find("gamepack"), std::string::npos);
  EXPECT_NE(text.find("evalsrc"), std::string::npos);
  EXPECT_NE(text.find("sequence length"), std::string::npos);
  std::string svg = dataset_stats_svg(d);
  EXPECT_EQ(svg.rfind("<svg", 0), 0u);
  EXPECT_GT(std::count(svg.begin(), svg.end(), '\n'), 20);
}

TEST_F(DatasetBuild, CorruptShardAndMissingManifestAreErrors) {
  fs::path dir = temp_dir("corrupt");
  fs::copy(*dir_, dir, fs::copy_options::recursive);
  Dataset d = Dataset::open(dir.string());
  const auto& w = d.manifest().at("samples").at(1);
  {
    std::fstream f(dir / w.at("shard").get<std::string>(), std::ios::in | std::ios::out | std::ios::binary);
    f.seekp(w.at("offset").get<int64_t>() + 40);
    f.put('\x7f');
  }
  try {
    d.load(1);
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("checksum"), std::string::npos) << e.what();
  }
  EXPECT_NO_THROW(d.load(0));
  fs::resize_file(dir / "shard-00000.tmds", 20);
  EXPECT_THROW(Dataset::open(dir.string()), Error);
  fs::remove(dir / "manifest.json");
  EXPECT_THROW(Dataset::open(dir.string()), Error);
  fs::remove_all(dir);
}

// A manifest whose counts lie (negative, wrapped around 2^64, floats) is refused by `dataset
// stats` and `dataset export` with one line naming the sample and field: `stats` crashed on a
// negative face count, and an offset near 2^64 wrapped past the bounds check into a 3 GB read.
TEST_F(DatasetBuild, LyingManifestCountsAreRefusedThroughTheCli) {
  const std::string cli = treemesh::test::cli();
  for (const char* field : {"faces", "components", "offset", "length", "index"})
    for (const char* value : {"-5", "18446744070488326156", "1e300"}) {
      fs::path dir = temp_dir("lying");
      fs::copy(*dir_, dir, fs::copy_options::recursive);
      nlohmann::json m = nlohmann::json::parse(slurp((dir / "manifest.json").string()));
      m["samples"][1][field] = nlohmann::json::parse(value);
      std::ofstream((dir / "manifest.json").string()) << m.dump();
      for (const std::string& cmd : {std::string("dataset stats "), "dataset export --split train -o " + dir.string() + "_out "}) {
        const std::string out = dir.string() + ".out";
        const int st = std::system((cli + " " + cmd + dir.string() + " > " + out + " 2>&1").c_str());
        EXPECT_EQ(WEXITSTATUS(st), 1) << field << "=" << value << " " << cmd << slurp(out);
        const std::string msg = slurp(out);
        EXPECT_NE(msg.find("treemesh: error: "), std::string::npos) << msg;
        EXPECT_NE(msg.find(std::string("sample 1")), std::string::npos) << field << "=" << value << ": " << msg;
        EXPECT_FALSE(fs::exists(dir.string() + "_out/SAMPLES.tsv"));
        fs::remove(out);
      }
      fs::remove_all(dir);
      fs::remove_all(dir.string() + "_out");
    }
}

// export on a full disk (a file-size limit, SIGXFSZ ignored) leaves neither OUT nor
// OUT.partial; a folder that is not an earlier export is never replaced; a second export
// replaces the first.
TEST_F(DatasetBuild, ExportIsAllOrNothing) {
  const std::string cli = treemesh::test::cli();
  const fs::path out = temp_dir("export_atomic");
  const std::string cmd = cli + " dataset export " + dir_->string() + " --split train -o " + out.string();
  EXPECT_NE(std::system(("trap '' XFSZ; ulimit -f 1; " + cmd + " > /dev/null 2>&1").c_str()), 0);
  EXPECT_FALSE(fs::exists(out));
  EXPECT_FALSE(fs::exists(out.string() + ".partial"));
  ASSERT_EQ(std::system((cmd + " > /dev/null 2>&1").c_str()), 0);
  ASSERT_TRUE(fs::exists(out / "SAMPLES.tsv"));
  ASSERT_EQ(std::system((cmd + " > /dev/null 2>&1").c_str()), 0);
  const fs::path other = temp_dir("export_other");
  fs::create_directories(other);
  std::ofstream(other / "keep.txt") << "mine";
  EXPECT_EQ(WEXITSTATUS(std::system((cli + " dataset export " + dir_->string() + " --split train -o " +
                                     other.string() + " > /dev/null 2>&1").c_str())),
            1);
  EXPECT_TRUE(fs::exists(other / "keep.txt"));
  // a folder named OUT.partial that no export made is kept, and the export refused
  fs::create_directories(out.string() + ".partial");
  std::ofstream(out.string() + ".partial/keep.txt") << "mine";
  EXPECT_EQ(WEXITSTATUS(std::system((cmd + " > /dev/null 2>&1").c_str())), 1);
  EXPECT_TRUE(fs::exists(out.string() + ".partial/keep.txt"));
  EXPECT_FALSE(fs::exists(out / ".treemesh-staging"));
  fs::remove_all(out);
  fs::remove_all(out.string() + ".partial");
  fs::remove_all(other);
}

// The staging folder of "OUT/" lies beside OUT, not in it. Before, `export -o OUT/` wrote
// OUT/.partial, removed OUT (and the partial with it: an earlier export was lost) and ended
// in "filesystem error: cannot rename". A stale OUT.partial of a killed export (marked, with
// a file of its own) is started over, not merged into the new export.
TEST_F(DatasetBuild, ExportToOutWithATrailingSlashAndOverAStalePartial) {
  const std::string cli = treemesh::test::cli();
  const fs::path out = temp_dir("export_slash");
  const std::string cmd = cli + " dataset export " + dir_->string() + " --split train -o ";
  ASSERT_EQ(std::system((cmd + out.string() + " > /dev/null 2>&1").c_str()), 0);
  const std::string listing = slurp(out / "SAMPLES.tsv");
  const std::string log = out.string() + ".log";
  EXPECT_EQ(std::system((cmd + out.string() + "/ > " + log + " 2>&1").c_str()), 0) << slurp(log);
  EXPECT_EQ(slurp(out / "SAMPLES.tsv"), listing);
  EXPECT_FALSE(fs::exists(out / ".partial"));
  EXPECT_FALSE(fs::exists(out.string() + ".partial"));
  // a killed export's folder: marked as treemesh's, holding a file no export of this split writes
  const fs::path partial = out.string() + ".partial";
  fs::create_directories(partial);
  std::ofstream(partial / ".treemesh-staging") << "an export being written\n";
  std::ofstream(partial / "stale.obj") << "v 0 0 0\n";
  ASSERT_EQ(std::system((cmd + out.string() + " > " + log + " 2>&1").c_str()), 0) << slurp(log);
  EXPECT_FALSE(fs::exists(out / "stale.obj"));
  EXPECT_FALSE(fs::exists(partial));
  EXPECT_EQ(slurp(out / "SAMPLES.tsv"), listing);
  for (const fs::path& p : {out, partial, fs::path(log)}) fs::remove_all(p);
}

// build on a full disk (a file-size limit, SIGXFSZ ignored) fails with one line and leaves
// no OUT, only OUT.partial with its journal; the same command then resumes and gives the
// one-shot build; a failing rebuild leaves the existing OUT as it was; a folder that is
// not a dataset is never built into.
TEST_F(DatasetBuild, BuildIsAllOrNothingAndResumable) {
  const std::string cli = treemesh::test::cli();
  const fs::path out = temp_dir("build_atomic");
  const fs::path partial = out.string() + ".partial";
  const std::string cmd = cli + " dataset build " + corpus("gamepack") + " " + corpus("evalpack") + " -o " +
                          out.string() +
                          " --max-faces 1000 --val-permille 500 --samples-per-shard 3 --min-faces 50"
                          " --drop-nonmanifold 0 -q";
  const std::string log = out.string() + ".log";
  auto run = [&](const std::string& prefix) {
    const int st = std::system((prefix + cmd + " > " + log + " 2>&1").c_str());
    return WIFEXITED(st) ? WEXITSTATUS(st) : 128 + WTERMSIG(st);
  };
  EXPECT_EQ(run("trap '' XFSZ; ulimit -f 2; "), 1) << slurp(log);
  const std::string msg = slurp(log);
  EXPECT_EQ(std::count(msg.begin(), msg.end(), '\n'), 1) << msg;
  EXPECT_NE(msg.find(".partial kept"), std::string::npos) << msg;
  EXPECT_FALSE(fs::exists(out));
  EXPECT_TRUE(fs::exists(partial / ".work" / "journal.bin"));
  ASSERT_EQ(run(""), 0) << slurp(log);
  EXPECT_FALSE(fs::exists(partial));
  EXPECT_EQ(slurp(out / "manifest.json"), slurp(*dir_ / "manifest.json"));
  EXPECT_TRUE(fs::exists(out / ".work" / "journal.bin"));
  // a rebuild that fails leaves the dataset readable and unchanged
  const std::string before = slurp(out / "manifest.json");
  EXPECT_NE(run("trap '' XFSZ; ulimit -f 2; "), 0);
  EXPECT_EQ(slurp(out / "manifest.json"), before);
  EXPECT_NO_THROW(Dataset::open(out.string()).load(0));
  fs::remove_all(partial);
  // a rebuild that succeeds reads everything from the journal
  ASSERT_EQ(run(""), 0) << slurp(log);
  EXPECT_EQ(slurp(out / "manifest.json"), before);
  // a folder holding something else is refused, untouched
  const fs::path other = temp_dir("build_other");
  fs::create_directories(other);
  std::ofstream(other / "keep.txt") << "mine";
  const std::string other_cmd = cli + " dataset build " + corpus("gamepack") + " -o " + other.string() + " -q";
  EXPECT_EQ(WEXITSTATUS(std::system((other_cmd + " > " + log + " 2>&1").c_str())), 1);
  EXPECT_NE(slurp(log).find("not a dataset"), std::string::npos) << slurp(log);
  EXPECT_EQ(slurp(other / "keep.txt"), "mine");
  EXPECT_FALSE(fs::exists(other.string() + ".partial"));
  // a folder named OUT.partial that the build did not make is neither adopted nor deleted
  fs::remove_all(out);
  fs::create_directories(partial);
  std::ofstream(partial / "keep.txt") << "mine";
  EXPECT_EQ(run(""), 1);
  EXPECT_NE(slurp(log).find("was not made by dataset build"), std::string::npos) << slurp(log);
  EXPECT_EQ(slurp(partial / "keep.txt"), "mine");
  for (const fs::path& p : {out, partial, other, fs::path(log)}) fs::remove_all(p);
}

// dataset merge into a folder on a full disk leaves neither OUT nor OUT.partial.
TEST_F(DatasetBuild, MergeIsAllOrNothing) {
  const std::string cli = treemesh::test::cli();
  const fs::path out = temp_dir("merge_atomic");
  const std::string cmd = cli + " dataset merge " + dir_->string() + " -o " + out.string() + " -q";
  EXPECT_EQ(WEXITSTATUS(std::system(("trap '' XFSZ; ulimit -f 2; " + cmd + " > /dev/null 2>&1").c_str())), 1);
  EXPECT_FALSE(fs::exists(out));
  EXPECT_FALSE(fs::exists(out.string() + ".partial"));
  ASSERT_EQ(std::system((cmd + " > /dev/null 2>&1").c_str()), 0);
  EXPECT_NO_THROW(Dataset::open(out.string()));
  fs::remove_all(out);
}

// A shard whose header lies (bad magic, version 9) or that has bytes appended is refused at
// open by every command (stats and export accepted them); a flipped byte inside a record is
// caught by its CRC.
TEST_F(DatasetBuild, CorruptShardHeadersAndTailsAreRefused) {
  const std::string cli = treemesh::test::cli();
  struct Case {
    uint64_t offset;
    std::string bytes, fragment;
    bool append = false;
  };
  const std::vector<Case> cases = {{0, "X", "magic"}, {4, "\x09", "version"}, {0, "\xff\xff\xff\xff", "bytes after its last record", true}};
  for (const Case& c : cases) {
    fs::path dir = temp_dir("shard_header");
    fs::copy(*dir_, dir, fs::copy_options::recursive);
    const fs::path shard = dir / "shard-00000.tmds";
    if (c.append) {
      std::ofstream(shard, std::ios::binary | std::ios::app) << c.bytes;
    } else {
      std::fstream f(shard, std::ios::in | std::ios::out | std::ios::binary);
      f.seekp(std::streamoff(c.offset));
      f.write(c.bytes.data(), std::streamsize(c.bytes.size()));
    }
    for (const std::string& cmd : {std::string("dataset stats "), "dataset export --split train -o " + dir.string() + "_out "}) {
      const std::string out = dir.string() + ".out";
      const int st = std::system((cli + " " + cmd + dir.string() + " > " + out + " 2>&1").c_str());
      EXPECT_EQ(WEXITSTATUS(st), 1) << c.fragment << " " << cmd;
      EXPECT_NE(slurp(out).find(c.fragment), std::string::npos) << slurp(out);
      fs::remove(out);
    }
    fs::remove_all(dir);
    fs::remove_all(dir.string() + "_out");
  }
}

TEST(DatasetRepairBuild, DropNonManifoldKeepsTheFinnedBall) {
  fs::path dir = temp_dir("repair");
  BuildOptions o = fixture_options(dir);
  o.drop_nonmanifold = 0.1;
  BuildSummary s = build_dataset(o);
  EXPECT_EQ(s.rejected.count("non-manifold"), 0u);
  Dataset d = Dataset::open(dir.string());
  bool found = false;
  for (auto& m : d.manifest().at("samples"))
    if (name_of(m.at("path")) == "finned_ball.obj") {
      found = true;
      EXPECT_EQ(m.at("dropped_nonmanifold_faces").get<int>(), 3);  // 2 ball faces + the fin
      EXPECT_EQ(m.at("faces").get<int>(), 318);
    }
  EXPECT_TRUE(found);
  fs::remove_all(dir);
}

TEST(DatasetCli, StatsAndBadInput) {
  fs::path dir = temp_dir("cli");
  const std::string cli = treemesh::test::cli();
  std::string cmd = cli + " dataset build " + corpus("gamepack") + " -o " + dir.string() +
                    " --max-faces 1000 -q > " + (dir.string() + ".out") + " 2>&1";
  ASSERT_EQ(std::system(cmd.c_str()), 0);
  EXPECT_NE(slurp(dir.string() + ".out").find("rejection reason"), std::string::npos);
  // stats only reads the dataset; the plot goes where --svg says
  cmd = cli + " dataset stats " + dir.string() + " > " + dir.string() + ".out 2>&1";
  ASSERT_EQ(std::system(cmd.c_str()), 0);
  EXPECT_FALSE(fs::exists(dir / "stats.svg"));
  cmd = cli + " dataset stats " + dir.string() + " --svg " + dir.string() + ".svg > " + dir.string() + ".out 2>&1";
  ASSERT_EQ(std::system(cmd.c_str()), 0);
  EXPECT_TRUE(fs::exists(dir.string() + ".svg"));
  fs::remove(dir.string() + ".svg");
  cmd = cli + " dataset build /nonexistent/meshes -o " + dir.string() + "2 > " + dir.string() + ".out 2>&1";
  EXPECT_EQ(WEXITSTATUS(std::system(cmd.c_str())), 1);
  EXPECT_NE(slurp(dir.string() + ".out").find("treemesh: error: /nonexistent/meshes: no such"), std::string::npos);
  fs::remove_all(dir);
  fs::remove(dir.string() + ".out");
}

// dataset export writes every sample of a split as a mesh that reads back with the sample's
// face count, plus the licence list; a split with no samples is refused.
TEST(DatasetCli, ExportWritesEachSampleOfASplit) {
  fs::path dir = temp_dir("export"), out = temp_dir("export_out");
  build_dataset(fixture_options(dir));
  const Dataset d = Dataset::open(dir.string());
  const auto evals = d.split("eval");
  ASSERT_FALSE(evals.empty());
  const std::string cli = treemesh::test::cli();
  std::string cmd = cli + " dataset export " + dir.string() + " -o " + out.string() + " --split eval > " +
                    out.string() + ".out 2>&1";
  ASSERT_EQ(std::system(cmd.c_str()), 0) << slurp(out.string() + ".out");
  const std::string listing = slurp((out / "SAMPLES.tsv").string());
  int64_t files = 0;
  for (auto& e : fs::directory_iterator(out)) {
    if (e.path().extension() != ".obj") continue;
    ++files;
    const int64_t index = std::stoll(e.path().filename().string().substr(0, 5));
    EXPECT_EQ(d.sample(index).split, "eval");
    EXPECT_EQ(int64_t(read_mesh(e.path().string()).F.size()), d.sample(index).faces) << e.path();
    EXPECT_NE(listing.find(e.path().filename().string() + "\t"), std::string::npos);
    EXPECT_NE(listing.find(d.sample(index).license), std::string::npos);
  }
  EXPECT_EQ(files, int64_t(evals.size()));
  cmd = cli + " dataset export " + dir.string() + " -o " + out.string() + " --split nosuch > " + out.string() +
        ".out 2>&1";
  EXPECT_EQ(WEXITSTATUS(std::system(cmd.c_str())), 1);
  EXPECT_NE(slurp(out.string() + ".out").find("split 'nosuch' has no samples"), std::string::npos);
  fs::remove_all(dir);
  fs::remove_all(out);
  fs::remove(out.string() + ".out");
}

}  // namespace
}  // namespace treemesh
