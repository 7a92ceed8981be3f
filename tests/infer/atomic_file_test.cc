#include "sedmon/atomic_file.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <string>

#include "tests/scratch_mount.h"

namespace sed {
namespace {

namespace fs = std::filesystem;
using ::sed::testing::FileBytes;
using ::sed::testing::ScratchMount;

class AtomicFileTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("sed_atomic_file_" + std::to_string(::getpid()));
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  std::string Path(const std::string& name) const { return (dir_ / name).string(); }
  fs::path dir_;
};

Status WriteText(const std::string& path, const std::string& text) {
  return WriteFileAtomically(path, [&](std::ostream& out) { out << text; });
}

TEST_F(AtomicFileTest, WritesAndReplacesWithoutLeavingATemporary) {
  const std::string path = Path("r.csv");
  ASSERT_TRUE(WriteText(path, "a\n").ok());
  ASSERT_TRUE(WriteText(path, "b\n").ok());
  EXPECT_EQ(FileBytes(path), "b\n");
  EXPECT_FALSE(fs::exists(TempPathFor(path)));
}

// The temporary is beside the file, so the rename never crosses filesystems.
TEST_F(AtomicFileTest, TemporaryIsInTheSameFolder) {
  const std::string path = Path("r.csv");
  EXPECT_EQ(fs::path(TempPathFor(path)).parent_path(), fs::path(path).parent_path());
  EXPECT_NE(TempPathFor(path), path);
}

// The buffer overload (exported models) replaces a file the same way, also when the file is new.
TEST_F(AtomicFileTest, BytesReplaceWithoutLeavingATemporary) {
  const std::string path = Path("m.pt");
  ASSERT_TRUE(WriteFileAtomically(path, std::string_view("first")).ok());
  ASSERT_TRUE(WriteFileAtomically(path, std::string_view(std::string("se\0cond", 7))).ok());
  EXPECT_EQ(FileBytes(path), std::string("se\0cond", 7));
  EXPECT_FALSE(fs::exists(TempPathFor(path)));
}

// A temporary that cannot be created (a folder in its way) is an error naming it; the previous
// file stays.
TEST_F(AtomicFileTest, BlockedTemporaryKeepsThePreviousFile) {
  const std::string path = Path("r.csv");
  ASSERT_TRUE(WriteText(path, "previous\n").ok());
  fs::create_directory(TempPathFor(path));
  const Status s = WriteFileAtomically(path, std::string_view("new\n"));
  ASSERT_FALSE(s.ok());
  EXPECT_EQ(s.code(), StatusCode::kIoError);
  EXPECT_NE(s.message().find(TempPathFor(path)), std::string::npos) << s.message();
  EXPECT_EQ(FileBytes(path), "previous\n");
  fs::remove(TempPathFor(path));
}

TEST_F(AtomicFileTest, MissingFolderNamesThePath) {
  const Status s = WriteText(Path("no/such/r.csv"), "x");
  ASSERT_FALSE(s.ok());
  EXPECT_EQ(s.code(), StatusCode::kIoError);
  EXPECT_NE(s.message().find("no/such/r.csv"), std::string::npos) << s.message();
}

// A result file (predictions, cv or sweep JSON) bigger than the space left: an error naming the
// path, the previous file as it was, no temporary left.
TEST_F(AtomicFileTest, FullFilesystemKeepsThePreviousFile) {
  ScratchMount full(Path("full"), "size=256k");
  if (!full.mounted()) GTEST_SKIP() << "cannot mount a tmpfs (" << full.error() << ")";
  const std::string path = Path("full/r.csv");
  ASSERT_TRUE(WriteText(path, "previous\n").ok());
  full.Fill();
  const Status s = WriteText(path, std::string(1 << 20, 'y'));
  ASSERT_FALSE(s.ok());
  EXPECT_EQ(s.code(), StatusCode::kIoError);
  EXPECT_NE(s.message().find(path), std::string::npos) << s.message();
  EXPECT_NE(s.message().find("No space left on device"), std::string::npos) << s.message();
  EXPECT_EQ(FileBytes(path), "previous\n");
  EXPECT_FALSE(fs::exists(TempPathFor(path)));
}

TEST_F(AtomicFileTest, ReadOnlyFilesystemKeepsThePreviousFile) {
  ScratchMount ro(Path("ro"), "size=256k");
  if (!ro.mounted()) GTEST_SKIP() << "cannot mount a tmpfs (" << ro.error() << ")";
  const std::string path = Path("ro/r.csv");
  ASSERT_TRUE(WriteText(path, "previous\n").ok());
  ASSERT_TRUE(ro.RemountReadOnly());
  const Status s = WriteText(path, "new\n");
  ASSERT_FALSE(s.ok());
  EXPECT_NE(s.message().find(path), std::string::npos) << s.message();
  EXPECT_NE(s.message().find("Read-only file system"), std::string::npos) << s.message();
  EXPECT_EQ(FileBytes(path), "previous\n");
}

// Checked before any work (train_sed dialog-csv --out): what WriteFileAtomically would refuse after
// it.
TEST_F(AtomicFileTest, CheckOutputPathNamesAMissingFolderAFolderAndAReadOnlyOne) {
  EXPECT_TRUE(CheckOutputPath(Path("r.csv")).ok());
  Status s = CheckOutputPath(Path("no/such/r.csv"));
  EXPECT_EQ(s.code(), StatusCode::kIoError);
  EXPECT_NE(s.message().find("its folder " + Path("no/such") + " does not exist"),
            std::string::npos)
      << s.message();
  s = CheckOutputPath(dir_.string());
  EXPECT_NE(s.message().find("it is a folder"), std::string::npos) << s.message();
  ASSERT_TRUE(WriteText(Path("file"), "x").ok());
  s = CheckOutputPath(Path("file/r.csv"));
  EXPECT_NE(s.message().find(Path("file") + " is not a folder"), std::string::npos) << s.message();
  ScratchMount ro(Path("ro"), "size=256k");
  if (!ro.mounted()) GTEST_SKIP() << "cannot mount a tmpfs (" << ro.error() << ")";
  ASSERT_TRUE(ro.RemountReadOnly());
  s = CheckOutputPath(Path("ro/r.csv"));
  EXPECT_NE(
      s.message().find("its folder " + Path("ro") + " is not writable (Read-only file system)"),
      std::string::npos)
      << s.message();
}

// A folder a command creates (cv --plots, corpus synth --out): the nearest part that exists must be
// a writable folder.
TEST_F(AtomicFileTest, CheckOutputFolderAcceptsWhatCanBeCreatedAndNamesWhatCannot) {
  EXPECT_TRUE(CheckOutputFolder(dir_.string()).ok());
  EXPECT_TRUE(CheckOutputFolder(Path("new/deeper")).ok());
  EXPECT_TRUE(CheckOutputFolder(Path("new/deeper/")).ok());
  ASSERT_TRUE(WriteText(Path("file"), "x").ok());
  Status s = CheckOutputFolder(Path("file/plots"));
  EXPECT_EQ(s.code(), StatusCode::kIoError);
  EXPECT_NE(s.message().find("cannot create folder " + Path("file/plots") + ": " + Path("file") +
                             " is not a folder"),
            std::string::npos)
      << s.message();
  s = CheckOutputFolder(Path("file"));
  EXPECT_NE(s.message().find(Path("file") + " is not a folder"), std::string::npos) << s.message();
  ScratchMount ro(Path("ro"), "size=256k");
  if (!ro.mounted()) GTEST_SKIP() << "cannot mount a tmpfs (" << ro.error() << ")";
  ASSERT_TRUE(ro.RemountReadOnly());
  s = CheckOutputFolder(Path("ro/plots"));
  EXPECT_NE(s.message().find(Path("ro") + " is not writable (Read-only file system)"),
            std::string::npos)
      << s.message();
}

}  // namespace
}  // namespace sed
