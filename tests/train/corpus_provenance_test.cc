#include "sedmon/corpus_provenance.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include "sedmon/synth.h"

namespace sed {
namespace {

namespace fs = std::filesystem;

std::string TmpDir(const std::string& name) {
  const fs::path dir = fs::path(SED_BINARY_DIR) / "test_tmp" / "corpus_provenance" / name;
  fs::remove_all(dir);
  fs::create_directories(dir);
  return dir.string();
}

void Write(const std::string& path, const std::string& text) { std::ofstream(path) << text; }

TEST(CorpusProvenanceTest, SynthCorpusSaysItIsSynthetic) {
  const std::string dir = TmpDir("synth") + "/mini";
  SynthOptions o;
  o.interactions = 1;
  o.duration_scale = 0.05;
  o.threads = 1;
  o.seed = 4;
  ASSERT_TRUE(WriteSynthCorpus(o, dir, nullptr).ok());
  auto p = ReadCorpusProvenance(dir);
  ASSERT_TRUE(p.ok()) << p.status().ToString();
  EXPECT_EQ((*p)["synthetic"], true);
  EXPECT_EQ((*p)["name"], "mini");
  EXPECT_EQ((*p)["seed"], 4);
  EXPECT_EQ((*p)["interactions"], 1);
}

// A recorded corpus has no corpus.json: nothing says, and the report says nothing is said.
TEST(CorpusProvenanceTest, FolderWithoutFileIsNotCalledSynthetic) {
  const std::string dir = TmpDir("recorded");
  auto p = ReadCorpusProvenance(dir + "/");
  ASSERT_TRUE(p.ok());
  EXPECT_TRUE((*p)["synthetic"].is_null());
  EXPECT_EQ((*p)["name"], "recorded");
}

TEST(CorpusProvenanceTest, BadFileIsAnErrorNamingFileAndField) {
  const std::string dir = TmpDir("bad");
  Write(dir + "/corpus.json", "[1, 2]");
  auto p = ReadCorpusProvenance(dir);
  ASSERT_FALSE(p.ok());
  EXPECT_NE(p.status().ToString().find(dir + "/corpus.json: not a JSON object"), std::string::npos)
      << p.status().ToString();
  Write(dir + "/corpus.json", R"({"synthetic": "yes"})");
  p = ReadCorpusProvenance(dir);
  ASSERT_FALSE(p.ok());
  EXPECT_NE(p.status().ToString().find("synthetic: expected true or false"), std::string::npos)
      << p.status().ToString();
  EXPECT_FALSE(WriteCorpusProvenance(dir, {{"generator", "x"}}).ok());
}

TEST(CorpusProvenanceTest, RecordedCorpusCanSayItIsReal) {
  const std::string dir = TmpDir("real");
  ASSERT_TRUE(WriteCorpusProvenance(dir, {{"synthetic", false}, {"source", "UE-HRI"}}).ok());
  auto p = ReadCorpusProvenance(dir);
  ASSERT_TRUE(p.ok());
  EXPECT_EQ((*p)["synthetic"], false);
  EXPECT_EQ((*p)["source"], "UE-HRI");
}

}  // namespace
}  // namespace sed
