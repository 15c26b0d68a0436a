// Options: typing, ranges, unknown keys with suggestions, defaults.
#include "issmpc/options.h"

#include <gtest/gtest.h>

#include "issmpc/error.h"

namespace issmpc {
namespace {

std::vector<OptionSpec> Schema() {
  return {OptionSpec::Double("sample_time_s", 10.0, "Ts", 0.0, 1e6, true),
          OptionSpec::Int("horizon_steps", 10, "N", 1, 1000), OptionSpec::Bool("warm_start", true, "warm start"),
          OptionSpec::String("algorithm", "LD_SLSQP", "NLopt algorithm", {"LD_SLSQP", "LD_MMA"}),
          OptionSpec::DoubleList("setpoints", {7.0}, "pH", 0.0, 14.0, 1)};
}

RawValue Text(const std::string& t) {
  RawValue r;
  r.text = t;
  r.location = "test.yaml:3:7";
  return r;
}
RawValue List(std::vector<std::string> items) {
  RawValue r;
  r.is_list = true;
  r.items = std::move(items);
  r.location = "test.yaml:4:3";
  return r;
}

std::string ErrorOf(const std::map<std::string, RawValue>& raw) {
  try {
    ParseOptions(Schema(), raw, "control");
  } catch (const InputError& e) {
    return e.what();
  }
  return "";
}

TEST(Options, DefaultsFilled) {
  const Options o = ParseOptions(Schema(), {}, "control");
  EXPECT_DOUBLE_EQ(o.GetDouble("sample_time_s"), 10.0);
  EXPECT_EQ(o.GetInt("horizon_steps"), 10);
  EXPECT_TRUE(o.GetBool("warm_start"));
  EXPECT_EQ(o.GetString("algorithm"), "LD_SLSQP");
  EXPECT_EQ(o.GetDoubleList("setpoints"), std::vector<double>{7.0});
}

TEST(Options, ParsesTypedValues) {
  const Options o = ParseOptions(Schema(),
                                 {{"sample_time_s", Text("2.5")},
                                  {"horizon_steps", Text("20")},
                                  {"warm_start", Text("false")},
                                  {"algorithm", Text("LD_MMA")},
                                  {"setpoints", List({"7", "8", "6.5"})}},
                                 "control");
  EXPECT_DOUBLE_EQ(o.GetDouble("sample_time_s"), 2.5);
  EXPECT_EQ(o.GetInt("horizon_steps"), 20);
  EXPECT_FALSE(o.GetBool("warm_start"));
  EXPECT_EQ(o.GetString("algorithm"), "LD_MMA");
  EXPECT_EQ(o.GetDoubleList("setpoints"), (std::vector<double>{7, 8, 6.5}));
}

TEST(Options, ScalarAcceptedAsOneElementList) {
  const Options o = ParseOptions(Schema(), {{"setpoints", Text("7.5")}}, "control");
  EXPECT_EQ(o.GetDoubleList("setpoints"), std::vector<double>{7.5});
}

TEST(Options, UnknownKeySuggestsClosestAndListsAllowed) {
  const std::string e = ErrorOf({{"sample_time", Text("10")}});
  EXPECT_NE(e.find("test.yaml:3:7"), std::string::npos) << e;
  EXPECT_NE(e.find("unknown key 'control.sample_time'"), std::string::npos) << e;
  EXPECT_NE(e.find("did you mean 'sample_time_s'"), std::string::npos) << e;
  EXPECT_NE(e.find("allowed: sample_time_s, horizon_steps"), std::string::npos) << e;
}

TEST(Options, WrongTypes) {
  EXPECT_NE(ErrorOf({{"horizon_steps", Text("ten")}}).find("'control.horizon_steps' must be an integer"),
            std::string::npos);
  EXPECT_NE(ErrorOf({{"horizon_steps", Text("2.5")}}).find("must be an integer"), std::string::npos);
  EXPECT_NE(ErrorOf({{"warm_start", Text("maybe")}}).find("must be true or false"), std::string::npos);
  EXPECT_NE(ErrorOf({{"sample_time_s", List({"1", "2"})}}).find("got a list"), std::string::npos);
  EXPECT_NE(ErrorOf({{"setpoints", List({"7", "x"})}}).find("'control.setpoints[1]'"), std::string::npos);
}

TEST(Options, OutOfRange) {
  const std::string zero = ErrorOf({{"sample_time_s", Text("0")}});
  EXPECT_NE(zero.find("out of range: must be a finite number > 0"), std::string::npos) << zero;
  EXPECT_NE(ErrorOf({{"horizon_steps", Text("-1")}}).find(">= 1"), std::string::npos);
  EXPECT_NE(ErrorOf({{"setpoints", List({"7", "15"})}}).find("<= 14"), std::string::npos);
  EXPECT_NE(ErrorOf({{"setpoints", List({})}}).find("at least 1 element"), std::string::npos);
  EXPECT_NE(ErrorOf({{"sample_time_s", Text(".nan")}}).find("finite"), std::string::npos);
  EXPECT_NE(ErrorOf({{"sample_time_s", Text(".inf")}}).find("finite"), std::string::npos);
}

TEST(Options, UnknownChoiceListsAllowedAndSuggests) {
  const std::string e = ErrorOf({{"algorithm", Text("LD_SLSQ")}});
  EXPECT_NE(e.find("unknown value 'LD_SLSQ' (allowed: LD_SLSQP, LD_MMA)"), std::string::npos) << e;
  EXPECT_NE(e.find("did you mean 'LD_SLSQP'"), std::string::npos) << e;
}

TEST(Options, FormatRoundTrips) {
  EXPECT_EQ(FormatOptionValue(10.0), "10");
  EXPECT_EQ(FormatOptionValue(0.1), "0.1");
  EXPECT_EQ(FormatOptionValue(-3.05e-3), "-0.00305");
  EXPECT_EQ(FormatOptionValue(std::vector<double>{1, 2.5}), "[1, 2.5]");
  EXPECT_EQ(FormatOptionValue(true), "true");
}

TEST(Options, ClosestName) {
  EXPECT_EQ(ClosestName("ph_reactr", {"ph_reactor", "lstm"}), "ph_reactor");
  EXPECT_EQ(ClosestName("zzzzzz", {"ph_reactor", "lstm"}), "");
}

}  // namespace
}  // namespace issmpc
