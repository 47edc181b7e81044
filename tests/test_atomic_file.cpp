// The io toolkit's output side: AtomicFile (exclusive unpredictable temporaries, never through
// a link, removed on every error path and by the signal-safe cleanup) and the boundary guard.
#include <doctest/doctest.h>

#include <dirent.h>
#include <sys/stat.h>
#include <unistd.h>

#include <new>
#include <set>
#include <stdexcept>
#include <string>
#include <vector>

#include "airtree/io/atomic_file.h"
#include "airtree/io/boundary.h"
#include "airtree/io/mesh_io.h"
#include "airtree/io/point_io.h"
#include "airtree/io/volume_writers.h"
#include "io_test_helpers.h"
#include "test_util.h"

using namespace airtree;
using namespace airtree::io;

namespace {

std::vector<std::string> list_dir(const std::string& dir) {
  std::vector<std::string> names;
  if (DIR* d = ::opendir(dir.c_str())) {
    while (const dirent* e = ::readdir(d)) {
      const std::string n = e->d_name;
      if (n != "." && n != "..") names.push_back(n);
    }
    ::closedir(d);
  }
  return names;
}

std::string read_text(const std::string& path) {
  const io_test::Bytes b = io_test::read_file(path);
  return std::string(b.begin(), b.end());
}

bool is_symlink(const std::string& path) {
  struct stat st;
  return ::lstat(path.c_str(), &st) == 0 && S_ISLNK(st.st_mode);
}

}  // namespace

TEST_CASE("an atomic write creates the file whole and leaves no temporary") {
  const std::string dir = airtree_test::temp_dir();
  const std::string text = "hello\n";
  REQUIRE(write_file_atomic(dir + "/a.txt", "text", text.data(), text.size()).ok());
  CHECK(read_text(dir + "/a.txt") == text);
  CHECK(list_dir(dir) == std::vector<std::string>{"a.txt"});
}

TEST_CASE("temporaries are fresh, unpredictable names next to the target") {
  const std::string dir = airtree_test::temp_dir();
  std::set<std::string> names;
  for (int i = 0; i < 20; ++i) {
    AtomicFile f;
    REQUIRE(f.open(dir + "/out.ply", "ply").ok());
    const std::string t = f.temp_path();
    CHECK(t.rfind(dir + "/out.ply.tmp-", 0) == 0);
    CHECK(t.size() == (dir + "/out.ply.tmp-").size() + 12);
    names.insert(t);
  }  // each discarded by its destructor
  CHECK(names.size() == 20);
  CHECK(list_dir(dir).empty());
}

TEST_CASE("a link at the target is replaced, its target is never written through") {
  const std::string dir = airtree_test::temp_dir();
  const std::string victim = dir + "/victim.txt";
  io_test::write_text(victim, "precious\n");
  REQUIRE(::symlink(victim.c_str(), (dir + "/r.json").c_str()) == 0);
  const std::string text = "{}\n";
  REQUIRE(write_file_atomic(dir + "/r.json", "json", text.data(), text.size()).ok());
  CHECK(read_text(victim) == "precious\n");
  CHECK_FALSE(is_symlink(dir + "/r.json"));
  CHECK(read_text(dir + "/r.json") == text);
}

TEST_CASE("links planted at the old fixed temporary names are left alone") {
  // Before the toolkit the CLI report went through REPORT.tmp-airtree and the phantom truth
  // through TRUTH.tmp, opened with fopen("wb"): a link there redirected the write.
  const std::string dir = airtree_test::temp_dir();
  const std::string victim = dir + "/victim.txt";
  io_test::write_text(victim, "precious\n");
  for (const char* planted : {"/r.json.tmp-airtree", "/r.json.tmp"})
    REQUIRE(::symlink(victim.c_str(), (dir + planted).c_str()) == 0);
  const std::string text = "{}\n";
  REQUIRE(write_file_atomic(dir + "/r.json", "json", text.data(), text.size()).ok());
  CHECK(read_text(victim) == "precious\n");
  CHECK(is_symlink(dir + "/r.json.tmp-airtree"));
}

TEST_CASE("every failure removes the temporary and leaves the target untouched") {
  const std::string dir = airtree_test::temp_dir();
  SUBCASE("a folder that does not exist") {
    const Status s = write_file_atomic(dir + "/no/such/x.bin", "bin", "x", 1);
    CHECK(s.code == StatusCode::kIoError);
    CHECK(s.detail.rfind(dir + "/no/such/x.bin: bin: cannot create a temporary file: ", 0) == 0);
  }
  SUBCASE("a write that is never committed") {
    io_test::write_text(dir + "/keep.txt", "old\n");
    {
      AtomicFile f;
      REQUIRE(f.open(dir + "/keep.txt", "text").ok());
      REQUIRE(f.write("new\n", 4).ok());
    }
    CHECK(read_text(dir + "/keep.txt") == "old\n");
  }
  SUBCASE("a rename onto a directory") {
    REQUIRE(::mkdir((dir + "/d").c_str(), 0755) == 0);
    REQUIRE(::mkdir((dir + "/d/x").c_str(), 0755) == 0);
    io_test::write_text(dir + "/d/x/f", "f");  // a non-empty directory cannot be replaced
    const Status s = write_file_atomic(dir + "/d/x", "bin", "x", 1);
    CHECK(s.code == StatusCode::kIoError);
    CHECK(s.detail.find("rename failed") != std::string::npos);
    CHECK(list_dir(dir + "/d") == std::vector<std::string>{"x"});
    CHECK(list_dir(dir + "/d/x") == std::vector<std::string>{"f"});
  }
}

TEST_CASE("the signal-safe cleanup unlinks the live temporaries only") {
  const std::string dir = airtree_test::temp_dir();
  const std::string done = "done\n";
  REQUIRE(write_file_atomic(dir + "/done.txt", "text", done.data(), done.size()).ok());
  AtomicFile a, b;
  REQUIRE(a.open(dir + "/a.bin", "bin").ok());
  REQUIRE(b.open(dir + "/b.bin", "bin").ok());
  REQUIRE(a.write("abc", 3).ok());
  CHECK(list_dir(dir).size() == 3);
  remove_temporaries_signal_safe();
  CHECK(list_dir(dir) == std::vector<std::string>{"done.txt"});
  // The registrations of committed outputs a host adds are unlinked by their own call.
  const int h = add_cleanup_path(dir + "/done.txt");
  CHECK(h >= 0);
  remove_paths_signal_safe();
  remove_cleanup_path(h);
  CHECK(list_dir(dir).empty());
}

TEST_CASE("every writer goes through the atomic file: nothing is left when the folder is missing") {
  const std::string dir = airtree_test::temp_dir();
  const std::string missing = dir + "/missing/";
  VolumeGeometry g;
  for (int a = 0; a < 3; ++a) g.dims[a] = 2;
  const std::vector<int16_t> v(8, 0);
  TriMesh m;
  m.vertices = {0, 0, 0, 1, 0, 0, 0, 1, 0};
  m.triangles = {0, 1, 2};
  CHECK(write_nifti(missing + "x.nii.gz", g, VoxelType::kI16, v.data()).code ==
        StatusCode::kIoError);
  CHECK(write_metaimage(missing + "x.mhd", g, VoxelType::kI16, v.data()).code ==
        StatusCode::kIoError);
  CHECK(write_mesh(missing + "x.ply", m, g).code == StatusCode::kIoError);
  CHECK(write_wall_points_ply(missing + "x.ply", {{1, 2, 3, 4}}).code == StatusCode::kIoError);
  CHECK(list_dir(dir).empty());
}

TEST_CASE("the boundary guard turns exceptions into statuses and runs the cleanup") {
  int cleaned = 0;
  auto cleanup = [&] { ++cleaned; };
  Status s = guarded(
      "x.nii: nifti", []() -> Status { throw std::bad_alloc(); }, cleanup);
  CHECK(s.code == StatusCode::kLimitExceeded);
  CHECK(s.detail == "x.nii: nifti: out of memory");
  s = guarded(
      "ctx", []() -> Status { throw std::length_error("vector"); }, cleanup);
  CHECK(s.code == StatusCode::kLimitExceeded);
  s = guarded(
      "ctx", []() -> Status { throw std::runtime_error("boom"); }, cleanup);
  CHECK(s.code == StatusCode::kInternal);
  CHECK(s.detail == "ctx: internal error: boom");
  s = guarded(
      "ctx", []() -> Status { throw 42; }, cleanup);
  CHECK(s.code == StatusCode::kInternal);
  s = guarded(
      "ctx", [] { return Status::Error(StatusCode::kInvalidInput, "bad"); }, cleanup);
  CHECK(s.detail == "bad");
  CHECK(cleaned == 5);
  s = guarded(
      "ctx", [] { return Status::Ok(); }, cleanup);
  CHECK(s.ok());
  CHECK(cleaned == 5);
}
