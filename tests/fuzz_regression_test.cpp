// Replays the fuzz inputs with the normal build: every file of tests/fuzz/regressions/<target>/ (inputs
// that once crashed a loader, each with its fix) and tests/fuzz/corpus/<target>/ goes through the same
// function the libFuzzer target calls (tests/fuzz/fuzz_inputs.h). A loader may reject an input with
// InputError; any other exception (or a crash, or under scripts/test --sanitize a sanitizer report)
// fails the test. The seeds that are valid files by construction (the checked-in scenarios and model
// files) must also be accepted, and the scenario dictionary must hold every scenario and plugin key.
#include <gtest/gtest.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include "fuzz/fuzz_inputs.h"
#include "test_util.h"

namespace issmpc {
namespace {

namespace fs = std::filesystem;

std::string Bytes(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

// Files (not folders, not README.md) directly in `dir`, sorted; empty when `dir` does not exist.
std::vector<fs::path> FilesIn(const fs::path& dir) {
  std::vector<fs::path> files;
  if (!fs::is_directory(dir)) return files;
  for (const auto& e : fs::directory_iterator(dir)) {
    if (e.is_regular_file() && e.path().filename() != "README.md") files.push_back(e.path());
  }
  std::sort(files.begin(), files.end());
  return files;
}

// The saved inputs of `target`: its regressions, then its checked-in corpus.
std::vector<fs::path> SavedInputs(const std::string& target) {
  const fs::path fuzz = fs::path(test::SourceDir()) / "tests" / "fuzz";
  std::vector<fs::path> files = FilesIn(fuzz / "regressions" / target);
  const std::vector<fs::path> corpus = FilesIn(fuzz / "corpus" / target);
  files.insert(files.end(), corpus.begin(), corpus.end());
  return files;
}

std::vector<fs::path> Matching(const fs::path& dir, const std::string& extension) {
  std::vector<fs::path> out;
  for (const fs::path& p : FilesIn(dir))
    if (p.extension() == extension) out.push_back(p);
  return out;
}

TEST(FuzzRegression, EveryTargetHasSavedInputs) {
  for (const std::string& target : fuzz::TargetNames()) {
    EXPECT_FALSE(SavedInputs(target).empty()) << "no inputs in tests/fuzz/corpus/" << target << "/";
  }
}

TEST(FuzzRegression, ScenarioInputs) {
  const PluginRegistry& registry = test::BuildRegistry();
  ASSERT_TRUE(registry.load_errors().empty()) << registry.load_errors().front();
  for (const fs::path& p : SavedInputs("scenario")) {
    SCOPED_TRACE(p.string());
    EXPECT_NO_THROW(fuzz::FeedScenario(Bytes(p), registry));
  }
}

TEST(FuzzRegression, ModelFileInputs) {
  for (const fs::path& p : SavedInputs("model_file")) {
    SCOPED_TRACE(p.string());
    EXPECT_NO_THROW(fuzz::FeedModelFile(Bytes(p)));
  }
}

TEST(FuzzRegression, DatasetMatInputs) {
  const fuzz::ScratchFile file("input.mat");
  for (const fs::path& p : SavedInputs("dataset_mat")) {
    SCOPED_TRACE(p.string());
    EXPECT_NO_THROW(fuzz::FeedDataFile(Bytes(p), file.path()));
  }
}

TEST(FuzzRegression, DatasetCsvInputs) {
  const fuzz::ScratchFile file("input.csv");
  for (const fs::path& p : SavedInputs("dataset_csv")) {
    SCOPED_TRACE(p.string());
    EXPECT_NO_THROW(fuzz::FeedDataFile(Bytes(p), file.path()));
  }
}

// The seeds scripts/fuzz copies from the tree are valid files: the harness must accept them (which
// for scenarios includes the AsRunYaml round trip), else the fuzzer starts from rejected inputs only.
TEST(FuzzRegression, CheckedInScenariosAndModelsAreAccepted) {
  const PluginRegistry& registry = test::BuildRegistry();
  const fs::path src = test::SourceDir();
  const std::vector<fs::path> scenarios = Matching(src / "scenarios", ".yaml");
  ASSERT_FALSE(scenarios.empty());
  for (const fs::path& p : scenarios) {
    SCOPED_TRACE(p.string());
    bool accepted = false;
    EXPECT_NO_THROW(accepted = fuzz::FeedScenario(Bytes(p), registry));
    EXPECT_TRUE(accepted);
  }
  std::vector<fs::path> models = Matching(src / "scenarios" / "models", ".json");
  const std::vector<fs::path> fixtures = Matching(src / "tests" / "fixtures", ".json");
  models.insert(models.end(), fixtures.begin(), fixtures.end());
  ASSERT_FALSE(models.empty());
  for (const fs::path& p : models) {
    SCOPED_TRACE(p.string());
    bool accepted = false;
    EXPECT_NO_THROW(accepted = fuzz::FeedModelFile(Bytes(p)));
    EXPECT_TRUE(accepted);
  }
}

// The libFuzzer dictionary of the scenario target must name every key, plugin and option, so mutations
// reach every section; a new key needs a new line there.
TEST(FuzzRegression, ScenarioDictionaryHasEveryKey) {
  const fs::path dict = fs::path(test::SourceDir()) / "tests" / "fuzz" / "scenario.dict";
  std::ifstream in(dict);
  ASSERT_TRUE(in) << "cannot read " << dict;
  // Entries are `"word"` or `name="word"` (libFuzzer's format); the words here need no escapes.
  std::set<std::string> present;
  std::string line;
  while (std::getline(in, line)) {
    if (line.empty() || line[0] == '#') continue;
    const auto open = line.find('"'), close = line.rfind('"');
    if (open != std::string::npos && close > open) present.insert(line.substr(open + 1, close - open - 1));
  }
  std::string missing;
  for (const std::string& w : fuzz::ScenarioDictionaryWords(test::BuildRegistry())) {
    if (!present.count(w)) missing += "\"" + w + "\"\n";
  }
  EXPECT_TRUE(missing.empty()) << "add these lines to tests/fuzz/scenario.dict:\n" << missing;
}

}  // namespace
}  // namespace issmpc
