#pragma once
// Helpers shared by the tests: paths of the build/source tree, a registry with the build's plugins,
// a shell command's status and output.
#include <sys/wait.h>

#include <array>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <map>
#include <memory>
#include <string>

#include <gtest/gtest.h>

#include "issmpc/lstm.h"
#include "issmpc/model.h"
#include "issmpc/options.h"
#include "issmpc/plugin.h"

namespace issmpc::test {

/// Substring check with the whole text in the failure message (gmock is not linked).
inline ::testing::AssertionResult Contains(const std::string& text, const std::string& part) {
  if (text.find(part) != std::string::npos) return ::testing::AssertionSuccess();
  return ::testing::AssertionFailure() << "'" << part << "' not found in: " << text;
}

inline std::string SourceDir() { return ISSMPC_SOURCE_DIR; }
inline std::string BinaryDir() { return ISSMPC_BINARY_DIR; }
inline std::string CliPath() { return ISSMPC_CLI; }

struct ShellResult {
  int status = -1;     // the exit status; -1 when the command did not exit normally
  std::string output;  // what it printed (redirect stderr into it with 2>&1)
};
/// Runs `command` with /bin/sh and collects its stdout.
inline ShellResult RunShell(const std::string& command) {
  ShellResult r;
  FILE* p = ::popen(command.c_str(), "r");
  if (p == nullptr) return r;
  std::array<char, 4096> buf{};
  while (std::fgets(buf.data(), buf.size(), p)) r.output += buf.data();
  const int st = ::pclose(p);
  r.status = WIFEXITED(st) ? WEXITSTATUS(st) : -1;
  return r;
}
/// ../shared/data as configured (ISSMPC_SHARED_DATA_DIR).
inline std::string SharedDataDir() { return ISSMPC_SHARED_DATA_DIR; }
/// Path of ../shared/data/<name>, or "" when it is absent.
inline std::string SharedDataFile(const std::string& name) {
  const std::string p = SharedDataDir() + "/" + name;
  return std::filesystem::exists(p) ? p : std::string();
}
/// A registry with every plugin module of the build loaded.
inline PluginRegistry& BuildRegistry() {
  static PluginRegistry* registry = [] {
    auto* r = new PluginRegistry();
    r->LoadFolder(ISSMPC_BUILD_PLUGIN_DIR);
    return r;
  }();
  return *registry;
}

/// Options of a plugin as a scenario would give them: each value YAML text, "[a, b]" a list of items.
inline std::map<std::string, RawValue> RawOptions(const std::map<std::string, std::string>& kv) {
  std::map<std::string, RawValue> raw;
  for (const auto& [k, v] : kv) {
    RawValue r;
    r.location = "test";
    if (!v.empty() && v.front() == '[') {
      r.is_list = true;
      std::string item;
      for (char ch : v.substr(1, v.size() - 2) + ",") {
        if (ch == ',') {
          r.items.push_back(item);
          item.clear();
        } else if (ch != ' ') {
          item += ch;
        }
      }
    } else {
      r.text = v;
    }
    raw[k] = r;
  }
  return raw;
}
/// The LSTM `m` behind the model seam: the build's `lstm` model plugin with m's weights (θ copied
/// exactly, so it computes what m computes).
inline std::unique_ptr<RecurrentModel> AsModel(const LstmModel& m) {
  auto model = BuildRegistry().CreateWithDefaults<RecurrentModel>("lstm");
  model->Initialize(ModelShape{m.nu(), m.ny(), {m.nx()}}, 0);
  Eigen::VectorXd theta(m.num_params());
  m.GetParams(theta.data());
  model->SetParams(theta);
  return model;
}
/// A fresh temporary folder for one test.
inline std::string TempDir(const std::string& tag) {
  const auto p = std::filesystem::temp_directory_path() / ("issmpc-test-" + tag + "-" + std::to_string(::getpid()));
  std::filesystem::remove_all(p);
  std::filesystem::create_directories(p);
  return p.string();
}

}  // namespace issmpc::test

/// Skips the current test with a message when the external data file is absent.
#define ISSMPC_REQUIRE_SHARED_DATA(var, name)                   \
  const std::string var = ::issmpc::test::SharedDataFile(name); \
  if (var.empty())                                              \
  GTEST_SKIP() << "external data set " << name << " not found in " << ::issmpc::test::SharedDataDir() << "; skipping"
