// Keeps docs/scenario-format.md true: every key of the scenario schema and every option of every
// built plugin must be documented there.
#include <gtest/gtest.h>

#include <algorithm>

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
      EXPECT_NE(doc.find("`" + o.name + "`"), std::string::npos)
          << "option " << d.name << "." << o.name << " undocumented";
    }
  }
}

// The plugin guide's console listings are generated from real runs (scripts/docs-listings, checked by
// the docs_listings test): a ```console block without the marker would be hand-written, and go stale.
TEST(Docs, PluginGuideListingsAreGenerated) {
  const std::string doc = ReadFile(test::SourceDir() + "/docs/writing-a-plugin.md");
  int listings = 0;
  for (std::size_t at = doc.find("```console\n"); at != std::string::npos; at = doc.find("```console\n", at + 1)) {
    const std::string marker = "<!-- listing -->\n";
    const bool marked = at >= marker.size() && doc.compare(at - marker.size(), marker.size(), marker) == 0;
    const std::size_t line =
        static_cast<std::size_t>(std::count(doc.begin(), doc.begin() + static_cast<long>(at), '\n')) + 1;
    EXPECT_TRUE(marked) << "docs/writing-a-plugin.md:" << line << ": a ```console block not marked <!-- listing -->";
    ++listings;
  }
  EXPECT_GE(listings, 10) << "the guide's listings (install, build, plugins, conformance) are missing";
}

}  // namespace
}  // namespace issmpc
