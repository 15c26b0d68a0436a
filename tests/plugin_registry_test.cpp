// The plugin registry: loading the build's modules, lookup by name, and clear refusals.
#include "issmpc/plugin.h"

#include <fstream>

#include <gtest/gtest.h>

#include "issmpc/error.h"
#include "issmpc/plant.h"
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

}  // namespace
}  // namespace issmpc
