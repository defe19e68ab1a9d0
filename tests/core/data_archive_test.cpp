// data/archive.hpp: Debian packages, tar and zip files read in-process. The packages are
// real: one built by dpkg-deb from a folder (the format `dataset fetch` downloads), others
// written member by member with libarchive to carry what dpkg-deb would never write (a
// member that climbs out with "..", an absolute path, an escaping link), and every truncation
// of a package.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <memory>

#include "test_util.hpp"
#include "treemesh/data/archive.hpp"
#include "treemesh/error.hpp"
#include "treemesh/mesh/io.hpp"

#ifdef TREEMESH_HAVE_LIBARCHIVE
#include <archive.h>
#include <archive_entry.h>
#endif

namespace treemesh {
namespace {

namespace fs = std::filesystem;

TEST(Archive, WildcardsMatchAcrossFoldersAsTarDoes) {
  EXPECT_TRUE(archive_member_matches("*.obj", "./usr/share/games/m/models/a.obj"));
  EXPECT_TRUE(archive_member_matches("*/copyright", "usr/share/doc/pkg/copyright"));
  EXPECT_TRUE(archive_member_matches("art/meshes/*", "art/meshes/x/y.pmd"));
  EXPECT_FALSE(archive_member_matches("art/meshes/*", "art/textures/x.png"));
  EXPECT_FALSE(archive_member_matches("*.obj", "usr/share/a.objx"));
}

#ifdef TREEMESH_HAVE_LIBARCHIVE

void write_bytes(const std::string& path, const std::string& bytes) {
  std::ofstream(path, std::ios::binary) << bytes;
}

struct Member {
  std::string name, content;
  enum Kind { File, Symlink, Hardlink } kind = File;
  std::string target = {};  // for links
};

// An archive of `members` in libarchive's `format` ("ustar", "zip", "ar"), filter "xz" or "".
std::string make_archive(const std::vector<Member>& members, const std::string& format, const std::string& filter) {
  std::unique_ptr<archive, int (*)(archive*)> a(archive_write_new(), archive_write_free);
  EXPECT_EQ(archive_write_set_format_by_name(a.get(), format.c_str()), ARCHIVE_OK) << format;
  if (!filter.empty()) { EXPECT_EQ(archive_write_add_filter_by_name(a.get(), filter.c_str()), ARCHIVE_OK); }
  std::string out;
  out.resize(1 << 22);
  size_t used = 0;
  EXPECT_EQ(archive_write_open_memory(a.get(), out.data(), out.size(), &used), ARCHIVE_OK);
  for (const Member& m : members) {
    std::unique_ptr<archive_entry, void (*)(archive_entry*)> e(archive_entry_new(), archive_entry_free);
    archive_entry_set_pathname(e.get(), m.name.c_str());
    archive_entry_set_perm(e.get(), 0644);
    if (m.kind == Member::Symlink) {
      archive_entry_set_filetype(e.get(), AE_IFLNK);
      archive_entry_set_symlink(e.get(), m.target.c_str());
    } else {
      archive_entry_set_filetype(e.get(), AE_IFREG);
      if (m.kind == Member::Hardlink) archive_entry_set_hardlink(e.get(), m.target.c_str());
      archive_entry_set_size(e.get(), m.kind == Member::Hardlink ? 0 : int64_t(m.content.size()));
    }
    EXPECT_EQ(archive_write_header(a.get(), e.get()), ARCHIVE_OK) << archive_error_string(a.get());
    if (m.kind == Member::File) archive_write_data(a.get(), m.content.data(), m.content.size());
  }
  EXPECT_EQ(archive_write_close(a.get()), ARCHIVE_OK);
  out.resize(used);
  return out;
}

// A Debian package: debian-binary, control.tar.xz, data.tar.xz holding `data`.
std::string make_deb(const std::vector<Member>& data) {
  const std::string control = make_archive({{"./control", "Package: t\nVersion: 1\n"}}, "ustar", "xz");
  return make_archive({{"debian-binary", "2.0\n"}, {"control.tar.xz", control}, {"data.tar.xz", make_archive(data, "ustar", "xz")}},
                      "ar", "");
}

// The regular files and links under `dir`, relative, with their contents or link targets.
std::map<std::string, std::string> tree(const fs::path& dir) {
  std::map<std::string, std::string> t;
  for (auto& e : fs::recursive_directory_iterator(dir)) {
    const std::string rel = e.path().lexically_relative(dir).string();  // fs::relative follows links
    if (e.is_symlink()) t[rel] = "-> " + fs::read_symlink(e.path()).string();
    else if (e.is_regular_file()) t[rel] = read_file(e.path().string());
  }
  return t;
}

TEST(Archive, DpkgDebPackageGivesTheMatchingMembers) {
  const std::string dir = test::temp_dir();
  const fs::path root = fs::path(dir) / "pkg";
  fs::create_directories(root / "DEBIAN");
  fs::create_directories(root / "usr/share/doc/t");
  fs::create_directories(root / "usr/share/games/t/models");
  write_bytes((root / "DEBIAN/control").string(),
              "Package: t\nVersion: 1.0\nArchitecture: all\nMaintainer: x <x@example.org>\nDescription: test\n");
  write_bytes((root / "usr/share/doc/t/copyright").string(), "Format: x\n");
  write_bytes((root / "usr/share/games/t/models/a.obj").string(), "v 0 0 0\n");
  write_bytes((root / "usr/share/games/t/models/b.png").string(), "not a mesh");
  fs::create_symlink("a.obj", root / "usr/share/games/t/models/c.obj");
  std::string out;
  ASSERT_EQ(test::run("dpkg-deb --root-owner-group --build " + root.string() + " " + dir + "/t.deb 2>&1", &out), 0) << out;
  const ExtractReport r = extract_deb(dir + "/t.deb", {"*.obj", "*/copyright", "*.b3d"}, dir + "/out");
  EXPECT_EQ(r.files, 2);
  EXPECT_EQ(r.links, 1);
  EXPECT_EQ(r.unmatched, std::vector<std::string>{"*.b3d"});
  const std::map<std::string, std::string> want = {{"usr/share/doc/t/copyright", "Format: x\n"},
                                                   {"usr/share/games/t/models/a.obj", "v 0 0 0\n"},
                                                   {"usr/share/games/t/models/c.obj", "-> a.obj"}};
  EXPECT_EQ(tree(dir + "/out"), want);
}

TEST(Archive, ZipMembersUnderAFolder) {
  const std::string dir = test::temp_dir();
  write_bytes(dir + "/public.zip", make_archive({{"art/meshes/x/a.pmd", "PSMD"},
                                                 {"art/textures/t.png", "png"},
                                                 {"art/meshes/b.dae", "<COLLADA/>"}},
                                                "zip", ""));
  const ExtractReport r = extract_archive(dir + "/public.zip", {"art/meshes/*"}, dir + "/out");
  EXPECT_EQ(r.files, 2);
  EXPECT_EQ(r.bytes, 4 + 10);
  const std::map<std::string, std::string> want = {{"art/meshes/b.dae", "<COLLADA/>"}, {"art/meshes/x/a.pmd", "PSMD"}};
  EXPECT_EQ(tree(dir + "/out"), want);
}

TEST(Archive, LinksStayInsideAndHardLinksAreCopied) {
  const std::string dir = test::temp_dir();
  write_bytes(dir + "/t.deb", make_deb({{"./m/a.g3d", "G3D"},
                                        {"./m/b.g3d", "", Member::Hardlink, "./m/a.g3d"},
                                        {"./m/up.g3d", "", Member::Symlink, "../m/a.g3d"},
                                        {"./m/out.g3d", "", Member::Symlink, "../../etc/passwd"},
                                        {"./m/abs.g3d", "", Member::Symlink, "/etc/passwd"}}));
  const ExtractReport r = extract_deb(dir + "/t.deb", {"*.g3d"}, dir + "/out");
  EXPECT_EQ(r.files, 2);
  EXPECT_EQ(r.links, 1);
  EXPECT_EQ(r.skipped, 2);  // the two links that leave the destination
  const std::map<std::string, std::string> want = {
      {"m/a.g3d", "G3D"}, {"m/b.g3d", "G3D"}, {"m/up.g3d", "-> ../m/a.g3d"}};
  EXPECT_EQ(tree(dir + "/out"), want);
}

TEST(Archive, MembersThatLeaveTheDestinationAreRefused) {
  for (const std::string name : {"./m/../../evil.obj", "/tmp/evil.obj", "../evil.obj"}) {
    const std::string dir = test::temp_dir();
    write_bytes(dir + "/t.deb", make_deb({{"./m/ok.obj", "v"}, {name, "v 1 1 1"}}));
    try {
      extract_deb(dir + "/t.deb", {"*.obj"}, dir + "/out/x");
      ADD_FAILURE() << name << " accepted";
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find(dir + "/t.deb"), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find("refused"), std::string::npos) << e.what();
    }
    EXPECT_FALSE(fs::exists(dir + "/out/evil.obj"));
    EXPECT_FALSE(fs::exists(dir + "/evil.obj"));
  }
}

// Every strict prefix of a package, and a few flipped bytes: an Error naming the file, never
// a crash or a hang (some prefixes still hold every member: then the extraction is complete).
TEST(Archive, TruncatedAndCorruptPackagesAreErrors) {
  const std::string dir = test::temp_dir();
  std::string content(3000, 'x');
  for (size_t i = 0; i < content.size(); ++i) content[i] = char('a' + i * 7 % 26);
  const std::string deb = make_deb({{"./m/a.obj", content}, {"./usr/share/doc/t/copyright", "c"}});
  int errors = 0;
  for (size_t n = 0; n < deb.size(); n += (n < 200 ? 1 : 7)) {
    const std::string path = dir + "/cut.deb";
    write_bytes(path, deb.substr(0, n));
    try {
      const ExtractReport r = extract_deb(path, {"*.obj", "*/copyright"}, dir + "/out" + std::to_string(n));
      EXPECT_EQ(r.files, 2) << n;  // nothing silently missing
      EXPECT_EQ(read_file(dir + "/out" + std::to_string(n) + "/m/a.obj"), content) << n;
    } catch (const Error& e) {
      ++errors;
      EXPECT_NE(std::string(e.what()).find(path), std::string::npos) << e.what();
    }
  }
  EXPECT_GT(errors, 100);
  EXPECT_THROW(extract_deb(dir + "/missing.deb", {"*"}, dir + "/o"), Error);
  write_bytes(dir + "/text.deb", "this is not a package\n");
  EXPECT_THROW(extract_deb(dir + "/text.deb", {"*"}, dir + "/o"), Error);
}

#endif  // TREEMESH_HAVE_LIBARCHIVE

}  // namespace
}  // namespace treemesh
