// Keeps docs/scenario-format.md true: every key of the scenario schema and every option of every
// built plugin must be documented there.
#include <gtest/gtest.h>

#include "issmpc/files.h"
#include "issmpc/scenario.h"
#include "test_util.h"

namespace issmpc {
namespace {

TEST(Docs, EveryScenarioKeyIsDocumented) {
  const std::string doc = ReadFile(test::SourceDir() + "/docs/scenario-format.md");
  for (const auto& k : GetScenarioSchema().keys) {
    EXPECT_NE(doc.find("`" + k.name + "`"), std::string::npos) << "docs/scenario-format.md lacks key " << k.name;
  }
}

TEST(Docs, EveryInTreePluginOptionIsDocumented) {
  const std::string doc = ReadFile(test::SourceDir() + "/docs/scenario-format.md");
  for (const auto& d : test::BuildRegistry().List()) {
    EXPECT_NE(doc.find("for `" + d.name + "`"), std::string::npos) << "no options section for plugin " << d.name;
    for (const auto& o : d.options) {
      EXPECT_NE(doc.find("`" + o.name + "`"), std::string::npos) << "option " << d.name << "." << o.name << " undocumented";
    }
  }
}

}  // namespace
}  // namespace issmpc
