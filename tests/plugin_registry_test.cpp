// The plugin registry: loading the build's modules, lookup by name, clear refusals (another ABI
// fingerprint or framework version, an option default outside its own schema) and the record of what
// the loader searched and loaded.
#include "issmpc/plugin.h"

#include <dlfcn.h>

#include <cctype>
#include <cstdlib>
#include <fstream>
#include <stdexcept>

#include <gtest/gtest.h>

#include "issmpc/error.h"
#include "issmpc/plant.h"
#include "issmpc/version.h"
#include "test_util.h"

namespace issmpc {
namespace {

TEST(PluginRegistry, LoadsBuildPlugins) {
  PluginRegistry& r = test::BuildRegistry();
  EXPECT_TRUE(r.load_errors().empty()) << r.load_errors().front();
  EXPECT_TRUE(r.Has(PluginCategory::kPlant, "ph_reactor"));
  const PluginDescriptor& d = r.Descriptor(PluginCategory::kPlant, "ph_reactor");
  EXPECT_FALSE(d.description.empty());
  EXPECT_NE(d.module_path.find("issmpc_plugin_plant_ph_reactor.so"), std::string::npos);
  auto plant = r.CreateWithDefaults<Plant>("ph_reactor");
  ASSERT_NE(plant, nullptr);
  EXPECT_EQ(plant->num_inputs(), 1);
}

TEST(PluginRegistry, UnknownNameListsKnownAndSuggests) {
  try {
    test::BuildRegistry().Descriptor(PluginCategory::kPlant, "ph_reactr");
    FAIL() << "expected an InputError";
  } catch (const InputError& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("unknown plant plugin 'ph_reactr'"), std::string::npos) << m;
    EXPECT_NE(m.find("known: "), std::string::npos) << m;
    EXPECT_NE(m.find("ph_reactor"), std::string::npos) << m;
    EXPECT_NE(m.find("did you mean 'ph_reactor'"), std::string::npos) << m;
  }
}

TEST(PluginRegistry, RefusesFilesThatAreNotModules) {
  const std::string dir = test::TempDir("registry");
  { std::ofstream(dir + "/issmpc_plugin_plant_bogus.so") << "not an ELF file"; }
  PluginRegistry r;
  r.LoadFolder(dir);
  ASSERT_EQ(r.load_errors().size(), 1u);
  EXPECT_NE(r.load_errors()[0].find("cannot be loaded"), std::string::npos) << r.load_errors()[0];
  EXPECT_TRUE(r.List().empty());
}

TEST(PluginRegistry, MissingFolderIsNotAnError) {
  PluginRegistry r;
  r.LoadFolder("/nonexistent/issmpc/plugins");
  EXPECT_TRUE(r.load_errors().empty());
  ASSERT_EQ(r.warnings().size(), 1u);  // a warning instead
  EXPECT_EQ(r.warnings()[0], "plugin folder '/nonexistent/issmpc/plugins' does not exist");
}

TEST(PluginRegistry, DirectRegistrationAndDuplicateFromModuleIsRefused) {
  PluginRegistry r;
  r.Add({PluginCategory::kPlant, "ph_reactor", "a stand-in", {}, ""},
        [](const Options&) -> std::unique_ptr<PluginObject> { return nullptr; });
  r.LoadModule(std::string(ISSMPC_BUILD_PLUGIN_DIR) + "/issmpc_plugin_plant_ph_reactor.so");
  ASSERT_EQ(r.load_errors().size(), 1u);
  EXPECT_NE(r.load_errors()[0].find("already loaded"), std::string::npos) << r.load_errors()[0];
  EXPECT_EQ(r.Descriptor(PluginCategory::kPlant, "ph_reactor").description, "a stand-in");
}

TEST(PluginRegistry, BuildModulesCarryThisFrameworksAbiFingerprint) {
  const std::string fingerprint = ISSMPC_PLUGIN_ABI;
  ASSERT_EQ(fingerprint.size(), 16u) << fingerprint;
  for (char c : fingerprint) EXPECT_TRUE(std::isxdigit(static_cast<unsigned char>(c))) << fingerprint;
  const std::string path = std::string(ISSMPC_BUILD_PLUGIN_DIR) + "/issmpc_plugin_plant_ph_reactor.so";
  void* handle = ::dlopen(path.c_str(), RTLD_NOW | RTLD_LOCAL);
  ASSERT_NE(handle, nullptr) << ::dlerror();
  using TextFn = const char* (*)();
  auto module_fingerprint = reinterpret_cast<TextFn>(::dlsym(handle, "issmpc_plugin_abi_fingerprint"));
  auto module_version = reinterpret_cast<TextFn>(::dlsym(handle, "issmpc_plugin_framework_version"));
  ASSERT_NE(module_fingerprint, nullptr);
  ASSERT_NE(module_version, nullptr);
  EXPECT_EQ(std::string(module_fingerprint()), fingerprint);
  EXPECT_EQ(std::string(module_version()), ISSMPC_VERSION_STRING);
  EXPECT_EQ(::dlsym(handle, "issmpc_plugin_abi_version"), nullptr) << "the integer ABI entry is gone";
  ::dlclose(handle);
}

// Loads `module` from the refused fixtures' folder; expects a refusal whose message contains every
// one of `expected`, nothing registered, and the module's registration function never called.
void ExpectRefused(const std::string& module, const std::vector<std::string>& expected) {
  const std::string path = std::string(ISSMPC_REFUSED_PLUGIN_DIR) + "/" + module;
  PluginRegistry r;
  ::testing::internal::CaptureStderr();
  const bool loaded = r.LoadModule(path);
  const std::string err = ::testing::internal::GetCapturedStderr();
  EXPECT_FALSE(loaded);
  EXPECT_EQ(err.find("wrong_abi_registered"), std::string::npos) << "the loader called the registration: " << err;
  ASSERT_EQ(r.load_errors().size(), 1u);
  const std::string& m = r.load_errors()[0];
  for (const std::string& part : expected)
    EXPECT_NE(m.find(part), std::string::npos) << "'" << part << "' not in: " << m;
  EXPECT_TRUE(r.List().empty());
}

TEST(PluginRegistry, RefusesAModuleOfAnotherAbiFingerprintNamingBoth) {
  ExpectRefused("issmpc_plugin_plant_other_fingerprint.so",
                {"issmpc_plugin_plant_other_fingerprint.so", "issmpc 99.0.0", "plugin ABI fingerprint 0123456789abcdef",
                 std::string("issmpc ") + ISSMPC_VERSION_STRING + " with plugin ABI fingerprint " + ISSMPC_PLUGIN_ABI,
                 "rebuild the module against this framework"});
}

TEST(PluginRegistry, RefusesAModuleOfAnotherFrameworkVersionWithTheSameFingerprint) {
  ExpectRefused("issmpc_plugin_plant_other_version.so",
                {"issmpc_plugin_plant_other_version.so", "built against issmpc 0.0.1-other, another framework version",
                 std::string("issmpc ") + ISSMPC_VERSION_STRING + " with plugin ABI fingerprint " + ISSMPC_PLUGIN_ABI,
                 "rebuild the module against this framework"});
}

TEST(PluginRegistry, RefusesAModuleWithTheOldIntegerAbi) {
  ExpectRefused("issmpc_plugin_plant_integer_abi.so", {"issmpc 0.0.9", "integer plugin ABI 999", "no ABI fingerprint",
                                                       std::string("plugin ABI fingerprint ") + ISSMPC_PLUGIN_ABI,
                                                       "rebuild the module against this framework"});
}

}  // namespace
}  // namespace issmpc

// ---- what the loader records: the folders searched, the modules tried -----------------------------

namespace issmpc {
namespace {

std::string RefusedModule(const std::string& module) { return std::string(ISSMPC_REFUSED_PLUGIN_DIR) + "/" + module; }

TEST(PluginLoaderRecord, NamesEveryModuleWithVersionFingerprintAndStatus) {
  PluginRegistry r;
  r.LoadFolder(ISSMPC_BUILD_PLUGIN_DIR, "test");
  r.LoadModule(RefusedModule("issmpc_plugin_plant_other_fingerprint.so"));
  ASSERT_EQ(r.search_path().size(), 1u);
  const PluginSearchFolder& f = r.search_path()[0];
  EXPECT_EQ(f.folder, ISSMPC_BUILD_PLUGIN_DIR);
  EXPECT_EQ(f.origin, "test");
  EXPECT_TRUE(f.problem.empty()) << f.problem;
  ASSERT_EQ(static_cast<std::size_t>(f.modules) + 1, r.modules().size());
  bool saw_ph_reactor = false;
  for (std::size_t i = 0; i + 1 < r.modules().size(); ++i) {
    const PluginModuleRecord& m = r.modules()[i];
    EXPECT_TRUE(m.loaded) << m.path << ": " << m.reason;
    EXPECT_EQ(m.framework_version, ISSMPC_VERSION_STRING) << m.path;
    EXPECT_EQ(m.abi_fingerprint, ISSMPC_PLUGIN_ABI) << m.path;
    EXPECT_TRUE(m.reason.empty()) << m.path;
    EXPECT_FALSE(m.plugins.empty()) << m.path;
    if (m.path == std::string(ISSMPC_BUILD_PLUGIN_DIR) + "/issmpc_plugin_plant_ph_reactor.so") {
      saw_ph_reactor = true;
      EXPECT_EQ(m.plugins, std::vector<std::string>{"plant ph_reactor"});
      EXPECT_EQ(r.Module(m.path), &m);
    }
  }
  EXPECT_TRUE(saw_ph_reactor);
  const PluginModuleRecord& refused = r.modules().back();
  EXPECT_FALSE(refused.loaded);
  EXPECT_EQ(refused.framework_version, "99.0.0");
  EXPECT_EQ(refused.abi_fingerprint, "0123456789abcdef");
  EXPECT_TRUE(refused.plugins.empty());
  ASSERT_EQ(r.load_errors().size(), 1u);
  EXPECT_EQ(refused.reason, r.load_errors()[0]);
  EXPECT_EQ(r.Module("/no/such/module.so"), nullptr);
}

// Loads `folder` alone and returns its one warning (expects no load error).
std::string FolderWarning(const std::string& folder) {
  PluginRegistry r;
  r.LoadFolder(folder, "ISSMPC_PLUGIN_PATH");
  EXPECT_TRUE(r.load_errors().empty()) << r.load_errors().front();
  EXPECT_EQ(r.search_path().size(), 1u);
  EXPECT_EQ(r.warnings().size(), 1u);
  return r.warnings().empty() ? std::string() : r.warnings()[0];
}

TEST(PluginLoaderRecord, AWrongSearchPathEntryIsAWarningNamingWhatIsWrong) {
  const std::string empty = test::TempDir("loader-empty");
  std::ofstream(empty + "/libsomething_else.so") << "not a plugin module by its name";
  EXPECT_EQ(FolderWarning(empty),
            "plugin folder '" + empty + "' (ISSMPC_PLUGIN_PATH) holds no plugin module (issmpc_plugin_*.so)");
  const std::string so = std::string(ISSMPC_BUILD_PLUGIN_DIR) + "/issmpc_plugin_plant_ph_reactor.so";
  EXPECT_EQ(FolderWarning(so), "plugin folder '" + so +
                                   "' (ISSMPC_PLUGIN_PATH) is a file, not a folder: the search path lists folders; "
                                   "give the folder that holds it ('" ISSMPC_BUILD_PLUGIN_DIR "')");
  const std::string semicolon = std::string(ISSMPC_BUILD_PLUGIN_DIR) + ";" + empty;
  const std::string w = FolderWarning(semicolon);
  EXPECT_NE(w.find("plugin folder '" + semicolon + "' (ISSMPC_PLUGIN_PATH) contains ';'"), std::string::npos) << w;
  EXPECT_NE(w.find("separates folders with ':'"), std::string::npos) << w;
  EXPECT_EQ(FolderWarning("/nonexistent/plugins"),
            "plugin folder '/nonexistent/plugins' (ISSMPC_PLUGIN_PATH) does not exist");
}

TEST(PluginLoaderRecord, AFolderListedTwiceIsSearchedOnce) {
  PluginRegistry r;
  r.LoadFolder(ISSMPC_BUILD_PLUGIN_DIR);
  const std::size_t modules = r.modules().size();
  r.LoadFolder(std::string(ISSMPC_BUILD_PLUGIN_DIR) + "/", "ISSMPC_PLUGIN_PATH");
  EXPECT_TRUE(r.load_errors().empty()) << r.load_errors().front();  // no "already loaded" per plugin
  EXPECT_EQ(r.modules().size(), modules);
  ASSERT_EQ(r.warnings().size(), 1u);
  EXPECT_NE(r.warnings()[0].find("is already on the search path (as '" ISSMPC_BUILD_PLUGIN_DIR "'): searched once"),
            std::string::npos)
      << r.warnings()[0];
}

TEST(PluginLoaderRecord, DefaultSearchPathKeepsTheOrderAndTheOriginOfEachFolder) {
  const std::string empty = test::TempDir("loader-order");
  const char* old = std::getenv("ISSMPC_PLUGIN_PATH");
  const std::string saved = old ? old : "";
  ::setenv("ISSMPC_PLUGIN_PATH", ("/nonexistent/a::" + empty + ":" ISSMPC_REFUSED_PLUGIN_DIR ";/b").c_str(), 1);
  PluginRegistry r;
  r.LoadDefault();
  const std::vector<std::string> path = PluginRegistry::DefaultSearchPath();
  if (old)
    ::setenv("ISSMPC_PLUGIN_PATH", saved.c_str(), 1);
  else
    ::unsetenv("ISSMPC_PLUGIN_PATH");
  ASSERT_EQ(r.search_path().size(), 4u);
  ASSERT_EQ(path.size(), 4u);
  EXPECT_EQ(r.search_path()[0].origin, "next to the executable");
  const std::vector<std::string> from_env = {"/nonexistent/a", empty, ISSMPC_REFUSED_PLUGIN_DIR ";/b"};
  for (std::size_t i = 0; i < from_env.size(); ++i) {
    EXPECT_EQ(r.search_path()[i + 1].folder, from_env[i]);
    EXPECT_EQ(path[i + 1], from_env[i]);
    EXPECT_EQ(r.search_path()[i + 1].origin, "ISSMPC_PLUGIN_PATH");
  }
  EXPECT_EQ(r.search_path()[1].problem, "does not exist");
  EXPECT_EQ(r.search_path()[2].problem, "holds no plugin module (issmpc_plugin_*.so)");
  EXPECT_EQ(r.search_path()[3].problem.rfind("contains ';'", 0), 0u) << r.search_path()[3].problem;
  EXPECT_EQ(r.warnings().size(), 3u);
}

TEST(PluginLoaderRecord, UnknownPluginNamesTheSearchPathAndEveryRefusedModule) {
  PluginRegistry r;
  r.LoadFolder(ISSMPC_BUILD_PLUGIN_DIR, "next to the executable");
  r.LoadFolder("/nonexistent/plugins", "ISSMPC_PLUGIN_PATH");
  r.LoadFolder(ISSMPC_REFUSED_PLUGIN_DIR, "ISSMPC_PLUGIN_PATH");
  try {
    r.Descriptor(PluginCategory::kPlant, "other_version");
    FAIL() << "expected an InputError";
  } catch (const InputError& e) {
    const std::string m = e.what();
    EXPECT_EQ(m.rfind("unknown plant plugin 'other_version' (known: ", 0), 0u) << m;
    EXPECT_NE(m.find("; plugin folders searched: " ISSMPC_BUILD_PLUGIN_DIR
                     ", /nonexistent/plugins (does not exist), " ISSMPC_REFUSED_PLUGIN_DIR "; refused: "),
              std::string::npos)
        << m;
    for (const char* module : {"other_fingerprint", "integer_abi", "other_version", "bad_default", "bad_choice"}) {
      EXPECT_NE(m.find(RefusedModule("issmpc_plugin_plant_" + std::string(module) + ".so")), std::string::npos)
          << module << " not named in: " << m;
    }
    EXPECT_NE(m.find("was built against issmpc 0.0.1-other, another framework version"), std::string::npos) << m;
    EXPECT_EQ(m.find('\n'), std::string::npos) << "one line: " << m;
  }
}

TEST(PluginLoaderRecord, CountsTheObjectsCreatedPerPlugin) {
  PluginRegistry r;
  r.Add({PluginCategory::kPlant, "counted", "a stand-in", {}, ""},
        [](const Options&) -> std::unique_ptr<PluginObject> { return nullptr; });
  EXPECT_EQ(r.CreatedCount(PluginCategory::kPlant, "counted"), 0u);
  r.CreateWithDefaults<Plant>("counted");
  r.CreateWithDefaults<Plant>("counted");
  EXPECT_EQ(r.CreatedCount(PluginCategory::kPlant, "counted"), 2u);
  EXPECT_EQ(r.CreatedCount(PluginCategory::kPlant, "other"), 0u);
  EXPECT_THROW(r.CreateWithDefaults<Plant>("other"), InputError);
  EXPECT_EQ(r.CreatedCount(PluginCategory::kPlant, "other"), 0u);
}

// ---- option defaults outside their own schema -----------------------------------------------------

// Loads `module` (refused fixtures); expects it refused with a message containing every `expected`,
// and nothing registered (the module's valid plant neither).
void ExpectSchemaRefused(const std::string& module, const std::vector<std::string>& expected) {
  PluginRegistry r;
  EXPECT_FALSE(r.LoadModule(RefusedModule(module)));
  EXPECT_TRUE(r.List().empty());
  ASSERT_EQ(r.load_errors().size(), 1u);
  ASSERT_EQ(r.modules().size(), 1u);
  EXPECT_FALSE(r.modules()[0].loaded);
  EXPECT_EQ(r.modules()[0].framework_version, ISSMPC_VERSION_STRING);  // a correct entry otherwise
  const std::string& m = r.load_errors()[0];
  for (const std::string& part : expected)
    EXPECT_NE(m.find(part), std::string::npos) << "'" << part << "' not in: " << m;
}

TEST(PluginRegistry, RefusesAModuleWhoseOptionDefaultIsOutsideItsRange) {
  ExpectSchemaRefused("issmpc_plugin_plant_bad_default.so",
                      {"plugin module " + RefusedModule("issmpc_plugin_plant_bad_default.so") + " is refused",
                       "plant plugin 'bad_default' option 'tolerance': default 5 is outside its own range "
                       "(a finite number > 0 and <= 1)",
                       "scenario.yaml", "fix the schema and rebuild the module"});
}

TEST(PluginRegistry, RefusesAModuleWhoseOptionDefaultIsNotOneOfItsChoices) {
  ExpectSchemaRefused("issmpc_plugin_plant_bad_choice.so",
                      {"plant plugin 'bad_choice' option 'method': default 'newton' is not one of its own choices "
                       "(one of: bfgs, lbfgs)"});
}

TEST(PluginRegistry, DirectRegistrationWithAnOutOfRangeDefaultIsApiMisuse) {
  PluginRegistry r;
  PluginDescriptor d{PluginCategory::kMpcSolver, "x", "", {OptionSpec::Int("max_iterations", 0, "", 1, 100)}, ""};
  try {
    r.Add(d, [](const Options&) -> std::unique_ptr<PluginObject> { return nullptr; });
    FAIL() << "expected std::invalid_argument";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("mpc_solver plugin 'x' option 'max_iterations': default 0 is outside its own "
                                         "range (an integer >= 1 and <= 100)"),
              std::string::npos)
        << e.what();
  }
  EXPECT_FALSE(r.Has(PluginCategory::kMpcSolver, "x"));
}

}  // namespace
}  // namespace issmpc
