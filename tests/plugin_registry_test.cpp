// The plugin registry: loading the build's modules, lookup by name, and clear refusals.
#include "issmpc/plugin.h"

#include <dlfcn.h>

#include <cctype>
#include <fstream>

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
  {
    std::ofstream(dir + "/issmpc_plugin_plant_bogus.so") << "not an ELF file";
  }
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
}

TEST(PluginRegistry, DirectRegistrationAndDuplicateFromModuleIsRefused) {
  PluginRegistry r;
  r.Add({PluginCategory::kPlant, "ph_reactor", "a stand-in", {}, ""}, [](const Options&) -> std::unique_ptr<PluginObject> {
    return nullptr;
  });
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
  for (const std::string& part : expected) EXPECT_NE(m.find(part), std::string::npos) << "'" << part << "' not in: " << m;
  EXPECT_TRUE(r.List().empty());
}

TEST(PluginRegistry, RefusesAModuleOfAnotherAbiFingerprintNamingBoth) {
  ExpectRefused("issmpc_plugin_plant_other_fingerprint.so",
                {"issmpc_plugin_plant_other_fingerprint.so", "issmpc 99.0.0", "plugin ABI fingerprint 0123456789abcdef",
                 std::string("issmpc ") + ISSMPC_VERSION_STRING + " with plugin ABI fingerprint " + ISSMPC_PLUGIN_ABI,
                 "rebuild the module against this framework"});
}

TEST(PluginRegistry, RefusesAModuleWithTheOldIntegerAbi) {
  ExpectRefused("issmpc_plugin_plant_integer_abi.so",
                {"issmpc 0.0.9", "integer plugin ABI 999", "no ABI fingerprint",
                 std::string("plugin ABI fingerprint ") + ISSMPC_PLUGIN_ABI, "rebuild the module against this framework"});
}

}  // namespace
}  // namespace issmpc
