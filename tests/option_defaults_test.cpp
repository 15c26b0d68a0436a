// DefaultValueProblem: a default that its own option would refuse (another type, outside the range,
// not among the choices, too short a list). The plugin loader refuses a schema with one
// (plugin_registry_test); the framework's own scenario schema and every in-tree plugin have none, so
// every run's scenario.yaml, which writes all defaults, reads back.
#include <cmath>
#include <limits>

#include <gtest/gtest.h>

#include "issmpc/options.h"
#include "issmpc/scenario.h"
#include "test_util.h"

namespace issmpc {
namespace {

TEST(OptionDefaults, AllowedDefaultsHaveNoProblem) {
  for (const OptionSpec& s : {OptionSpec::Double("a", 0.5, "", 0, 1, true), OptionSpec::Double("b", 1, "", 0, 1),
                              OptionSpec::Int("c", 3, "", 1, 10), OptionSpec::Bool("d", true, ""),
                              OptionSpec::String("e", "lbfgs", "", {"exact", "lbfgs"}), OptionSpec::String("f", "", ""),
                              OptionSpec::DoubleList("g", {0, 2}, "", 0, 2, 2),
                              OptionSpec::StringList("h", {"png"}, "", {"png", "pdf"}, 1)}) {
    EXPECT_EQ(DefaultValueProblem(s), "") << s.name;
  }
  // A required option has no default to check.
  EXPECT_EQ(DefaultValueProblem(OptionSpec::String("model_file", "", "", {"x"}).Required()), "");
  // A number option may hold an integer default (Options::GetDouble reads both).
  OptionSpec integer_for_double = OptionSpec::Double("i", 0, "", 0, 10);
  integer_for_double.default_value = std::int64_t{4};
  EXPECT_EQ(DefaultValueProblem(integer_for_double), "");
}

TEST(OptionDefaults, DefaultsTheirOwnOptionRefusesAreNamedWithTheRange) {
  EXPECT_EQ(DefaultValueProblem(OptionSpec::Double("a", 0, "", 0, 1, true)),
            "default 0 is outside its own range (a finite number > 0 and <= 1)");
  EXPECT_EQ(DefaultValueProblem(OptionSpec::Double("a", 1.5, "", 0, 1)),
            "default 1.5 is outside its own range (a finite number >= 0 and <= 1)");
  EXPECT_EQ(DefaultValueProblem(OptionSpec::Double("a", std::numeric_limits<double>::infinity(), "")),
            "default .inf is outside its own range (a finite number)");
  EXPECT_EQ(DefaultValueProblem(OptionSpec::Double("a", std::nan(""), "", 0)),
            "default .nan is outside its own range (a finite number >= 0)");
  EXPECT_EQ(DefaultValueProblem(OptionSpec::Int("n", 0, "", 1)),
            "default 0 is outside its own range (an integer >= 1)");
  EXPECT_EQ(DefaultValueProblem(OptionSpec::String("m", "newton", "", {"exact", "lbfgs"})),
            "default 'newton' is not one of its own choices (one of: exact, lbfgs)");
  EXPECT_EQ(DefaultValueProblem(OptionSpec::DoubleList("q", {1, -1}, "", 0)),
            "default [1, -1] is outside its own range (a list of finite numbers (each >= 0))");
  EXPECT_EQ(DefaultValueProblem(OptionSpec::DoubleList("q", {1}, "", 0, 2, 2)),
            "default [1] has 1 element(s), fewer than its own minimum of 2");
  EXPECT_EQ(DefaultValueProblem(OptionSpec::StringList("f", {"png", "gif"}, "", {"png", "pdf"})),
            "default [png, gif] is not one of its own choices (a list of: png, pdf)");
  EXPECT_EQ(DefaultValueProblem(OptionSpec::StringList("f", {}, "", {}, 1)),
            "default [] has 0 element(s), fewer than its own minimum of 1");
  OptionSpec wrong_type = OptionSpec::Int("n", 1, "");
  wrong_type.default_value = std::string("one");
  EXPECT_EQ(DefaultValueProblem(wrong_type), "default 'one' is not of the option's type (an integer)");
}

TEST(OptionDefaults, TheScenarioSchemaAndEveryInTreePluginReadBack) {
  for (const OptionSpec& k : GetScenarioSchema().keys) EXPECT_EQ(DefaultValueProblem(k), "") << k.name;
  // The loader refuses a plugin with such a default, so a clean load of the build says it for every
  // in-tree plugin; checked here by name too.
  const PluginRegistry& r = test::BuildRegistry();
  EXPECT_TRUE(r.load_errors().empty()) << r.load_errors().front();
  for (const PluginDescriptor& d : r.List()) {
    for (const OptionSpec& o : d.options) EXPECT_EQ(DefaultValueProblem(o), "") << d.name << "." << o.name;
  }
}

}  // namespace
}  // namespace issmpc
