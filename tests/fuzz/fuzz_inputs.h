#pragma once
// What each fuzz target does with one input, shared by the libFuzzer targets (tests/fuzz/fuzz_*.cpp,
// clang, ISSMPC_FUZZ=ON) and by the regression test that replays saved inputs with the normal build
// (tests/fuzz_regression_test.cpp). A loader may reject an input with InputError (its documented error
// type): Feed* then returns false. Any other exception escapes, and a crash is a crash: both are
// findings.
#include <unistd.h>

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <set>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

#include "issmpc/dataset.h"
#include "issmpc/error.h"
#include "issmpc/lstm_io.h"
#include "issmpc/plugin.h"
#include "issmpc/scenario.h"
#include "issmpc/signal_io.h"

namespace issmpc::fuzz {

/// The targets, by the folder names of their corpora (tests/fuzz/corpus/<target>/) and regressions
/// (tests/fuzz/regressions/<target>/).
inline const std::vector<std::string>& TargetNames() {
  static const std::vector<std::string> names{"scenario", "model_file", "dataset_mat", "dataset_csv"};
  return names;
}

/// Scenario loader: YAML text → Scenario (every key, plugin sections checked against the registry's
/// plugin schemas). A scenario that loads must print (AsRunYaml) a scenario that loads again to the
/// same text: a scenario as run is a valid scenario file (runner.cpp writes it into every run folder).
inline bool FeedScenario(std::string_view bytes, const PluginRegistry& registry) {
  const std::string text(bytes);
  std::string as_run;
  try {
    as_run = LoadScenarioText(text, "fuzz.yaml", {}, registry).AsRunYaml();
  } catch (const InputError&) {
    return false;
  }
  std::string again;
  try {
    again = LoadScenarioText(as_run, "fuzz-as-run.yaml", {}, registry).AsRunYaml();
  } catch (const InputError& e) {
    throw std::logic_error(std::string("a loaded scenario's AsRunYaml() does not load again: ") + e.what() +
                           "\n--- as run ---\n" + as_run);
  }
  if (again != as_run) {
    throw std::logic_error("AsRunYaml() is not a fixed point:\n--- first ---\n" + as_run + "\n--- second ---\n" +
                           again);
  }
  return true;
}

/// Model-file loader: JSON text → LstmModelFile (shapes, finiteness, normalisation, certificate).
inline bool FeedModelFile(std::string_view bytes) {
  try {
    ParseModelFile(std::string(bytes), "fuzz.json");
    return true;
  } catch (const InputError&) {
    return false;
  }
}

/// A file in a folder of this process's own (<tmp>/issmpc-fuzz-<pid>/<name>), removed with the folder
/// when the object is destroyed.
class ScratchFile {
 public:
  explicit ScratchFile(const std::string& name)
      : dir_(std::filesystem::temp_directory_path() / ("issmpc-fuzz-" + std::to_string(::getpid()))) {
    std::filesystem::create_directories(dir_);
    path_ = (dir_ / name).string();
  }
  ~ScratchFile() {
    std::error_code ec;
    std::filesystem::remove_all(dir_, ec);
  }
  ScratchFile(const ScratchFile&) = delete;
  ScratchFile& operator=(const ScratchFile&) = delete;
  const std::string& path() const { return path_; }

 private:
  std::filesystem::path dir_;
  std::string path_;
};

/// Writes `bytes` to `path` (the loaders read files: their extension selects the format).
inline void WriteBytes(std::string_view bytes, const std::string& path) {
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  if (!out) throw std::runtime_error("fuzz: cannot write " + path);
}

/// Data-set and signal loaders on one file (`path` ends in .mat or .csv): LoadDataset (dataset_io.cpp)
/// and ReadSignal with its default variable/column (signal_io.cpp). True when either accepted it.
inline bool FeedDataFile(std::string_view bytes, const std::string& path) {
  WriteBytes(bytes, path);
  bool accepted = false;
  try {
    LoadDataset(path);
    accepted = true;
  } catch (const InputError&) {
  }
  try {
    ReadSignal(path);
    accepted = true;
  } catch (const InputError&) {
  }
  return accepted;
}

/// The words the scenario target's dictionary (tests/fuzz/scenario.dict) must hold so the fuzzer can
/// reach every key: each part of every scenario key, the plugin sections and their `name`/`options`,
/// the plugin names and their option names, and the allowed values of string options.
inline std::set<std::string> ScenarioDictionaryWords(const PluginRegistry& registry) {
  std::set<std::string> words;
  auto add_option = [&](const OptionSpec& spec) {
    std::string::size_type start = 0;
    while (true) {
      const auto dot = spec.name.find('.', start);
      words.insert(spec.name.substr(start, dot == std::string::npos ? std::string::npos : dot - start));
      if (dot == std::string::npos) break;
      start = dot + 1;
    }
    words.insert(spec.choices.begin(), spec.choices.end());
  };
  const ScenarioSchema& schema = GetScenarioSchema();
  for (const OptionSpec& spec : schema.keys) add_option(spec);
  for (const PluginSectionSpec& section : schema.plugin_sections) {
    words.insert({section.section, "name", "options"});
  }
  for (const PluginSetSpec& set : schema.plugin_sets) words.insert(set.section);
  for (const PluginDescriptor& d : registry.List()) {
    words.insert(d.name);
    for (const OptionSpec& spec : d.options) add_option(spec);
  }
  words.erase("");
  return words;
}

}  // namespace issmpc::fuzz
