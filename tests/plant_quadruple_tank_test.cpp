// Tests of the plant/quadruple_tank plugin (Johansson 2000). Golden numbers: the steady levels of the
// paper's Table 2 (rounded there to 0.1 cm) and their exact values at the table's voltages as
// docs/plants.md#quadruple-tank gives them (2 decimals); the emptying time of a tank without inflow,
// from Torricelli's law in closed form. The reference right-hand side below is eq. (1) written out
// again, independently of the plugin's quadruple_tank_model.h. The suite is named after the plugin.
#include <cmath>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <gtest/gtest.h>

#include "issmpc/error.h"
#include "issmpc/options.h"
#include "issmpc/plant.h"
#include "test_util.h"

namespace {

using issmpc::Plant;
using issmpc::PlantResult;
using issmpc::PlantStatus;

using issmpc::test::Contains;

issmpc::RawValue Raw(const std::string& text) {
  issmpc::RawValue v;
  if (!text.empty() && text.front() == '[') {
    v.is_list = true;
    std::string inner = text.substr(1, text.size() - 2);
    for (std::size_t start = 0; start < inner.size();) {
      const std::size_t comma = inner.find(',', start);
      v.items.push_back(inner.substr(start, comma == std::string::npos ? std::string::npos : comma - start));
      if (comma == std::string::npos) break;
      start = comma + 1;
    }
  } else {
    v.text = text;
  }
  return v;
}

std::unique_ptr<Plant> MakePlant(const std::map<std::string, std::string>& options = {}) {
  auto& registry = issmpc::test::BuildRegistry();
  std::map<std::string, issmpc::RawValue> raw;
  for (const auto& [k, v] : options) raw[k] = Raw(v);
  return registry.Create<Plant>(
      "quadruple_tank",
      issmpc::ParseOptions(registry.Descriptor(issmpc::PluginCategory::kPlant, "quadruple_tank").options, raw,
                           "plant.options"));
}

std::string ErrorOf(const std::map<std::string, std::string>& options) {
  try {
    MakePlant(options);
  } catch (const issmpc::InputError& e) {
    return e.what();
  }
  return "";
}

Eigen::VectorXd V(double v1, double v2) { return Eigen::Vector2d(v1, v2); }

Eigen::VectorXd SteadyStateOf(const Plant& plant, const Eigen::VectorXd& v) {
  Eigen::VectorXd h;
  const PlantResult r = plant.SteadyState(v, &h);
  EXPECT_TRUE(r.ok()) << r.message;
  return h;
}

// ---- Independent reference: Johansson (2000), eq. (1) and Tables 1, 2 ------------------------
struct Ref {
  double g1, g2, k1, k2;
};
constexpr Ref kPminus{0.70, 0.60, 3.33, 3.35}, kPplus{0.43, 0.34, 3.14, 3.29};
constexpr double kA[4] = {28, 32, 28, 32}, ka[4] = {0.071, 0.057, 0.071, 0.057}, kG = 981;

Eigen::Vector4d RefRhs(const Ref& p, const Eigen::Vector4d& h, const Eigen::VectorXd& v) {
  auto out = [&](int i) { return h[i] > 0 ? ka[i] * std::sqrt(2 * kG * h[i]) : 0.0; };
  return {(-out(0) + out(2) + p.g1 * p.k1 * v[0]) / kA[0], (-out(1) + out(3) + p.g2 * p.k2 * v[1]) / kA[1],
          (-out(2) + (1 - p.g2) * p.k2 * v[1]) / kA[2], (-out(3) + (1 - p.g1) * p.k1 * v[0]) / kA[3]};
}

// ---- Registration, info and the paper's operating points -------------------------------------
TEST(quadruple_tank, RegisteredWithTwoInputsTwoOutputsFourLevels) {
  auto& registry = issmpc::test::BuildRegistry();
  ASSERT_TRUE(registry.Has(issmpc::PluginCategory::kPlant, "quadruple_tank"));
  for (const auto& spec : registry.Descriptor(issmpc::PluginCategory::kPlant, "quadruple_tank").options) {
    EXPECT_FALSE(spec.doc.empty()) << spec.name;
  }
  const auto plant = MakePlant();
  const issmpc::PlantInfo& info = plant->info();
  EXPECT_EQ(info.input_names, (std::vector<std::string>{"v1", "v2"}));
  EXPECT_EQ(info.output_units, (std::vector<std::string>{"V", "V"}));
  EXPECT_EQ(info.state_names, (std::vector<std::string>{"h1", "h2", "h3", "h4"}));
  EXPECT_EQ(info.input_min, V(1.5, 1.5));
  EXPECT_EQ(info.input_max, V(3.7, 3.7));
  EXPECT_EQ(info.parameter_names.size(), 8u);
}

// docs/plants.md#quadruple-tank: (12.26, 12.78, 1.63, 1.41) cm at P− and (12.44, 13.17, 4.73, 4.99) cm
// at P+, the paper's (12.4, 12.7, 1.8, 1.4) and (12.6, 13.0, 4.8, 4.9) within 0.2 cm.
TEST(quadruple_tank, SteadyStatesMatchThePapersTable) {
  struct Case {
    const char* point;
    double v;
    Eigen::Vector4d exact, paper;
  };
  const Case cases[] = {
      {"minimum_phase", 3.00, {12.26, 12.78, 1.63, 1.41}, {12.4, 12.7, 1.8, 1.4}},
      {"nonminimum_phase", 3.15, {12.44, 13.17, 4.73, 4.99}, {12.6, 13.0, 4.8, 4.9}},
  };
  for (const Case& c : cases) {
    const auto plant = MakePlant({{"operating_point", c.point}});
    const Eigen::VectorXd h = SteadyStateOf(*plant, V(c.v, c.v));
    ASSERT_EQ(h.size(), 4);
    EXPECT_LT((h - c.exact).cwiseAbs().maxCoeff(), 0.005 + 1e-12) << c.point << ": " << h.transpose();
    EXPECT_LT((h - c.paper).cwiseAbs().maxCoeff(), 0.2) << c.point;
    // A rest of the independent right-hand side, and y = k_c (h1, h2).
    const Ref& ref = std::string(c.point) == "minimum_phase" ? kPminus : kPplus;
    EXPECT_LT(RefRhs(ref, h, V(c.v, c.v)).cwiseAbs().maxCoeff(), 1e-13);
    EXPECT_LT((plant->OutputAt(h) - Eigen::Vector2d(0.5 * h[0], 0.5 * h[1])).norm(), 1e-15);
  }
}

TEST(quadruple_tank, AdvanceFollowsTheIndependentEquations) {
  const auto plant = MakePlant({{"operating_point", "nonminimum_phase"}});
  const Eigen::VectorXd v = V(3.6, 1.6);
  Eigen::Vector4d h = SteadyStateOf(*plant, V(2.0, 3.0));
  ASSERT_TRUE(plant->Reset(h).ok());
  // The reference: RK4 of the independent right-hand side, 100× finer than the plugin's default step.
  const double dt = 1e-3;
  for (int sample = 0; sample < 30; ++sample) {
    ASSERT_TRUE(plant->Advance(v, 5.0).ok());
    for (int k = 0; k < 5000; ++k) {
      const Eigen::Vector4d k1 = RefRhs(kPplus, h, v), k2 = RefRhs(kPplus, h + 0.5 * dt * k1, v);
      const Eigen::Vector4d k3 = RefRhs(kPplus, h + 0.5 * dt * k2, v), k4 = RefRhs(kPplus, h + dt * k3, v);
      h += dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4);
    }
    ASSERT_LT((plant->state() - h).cwiseAbs().maxCoeff(), 1e-9) << "sample " << sample;
  }
  EXPECT_DOUBLE_EQ(plant->time_s(), 150.0);
  // A 10× finer integration step changes no level by more than 1e-9 cm (the option's documentation).
  const auto fine = MakePlant({{"operating_point", "nonminimum_phase"}, {"integration_step_s", "0.01"}});
  ASSERT_TRUE(fine->Reset(SteadyStateOf(*fine, V(2.0, 3.0))).ok());
  for (int sample = 0; sample < 30; ++sample) ASSERT_TRUE(fine->Advance(v, 5.0).ok());
  EXPECT_LT((fine->state() - plant->state()).cwiseAbs().maxCoeff(), 1e-9);
}

// Torricelli: a tank without inflow drains as √h(t) = √h0 − (a / A) √(g / 2) t and is empty at
// T = (A / a) √(2 h0 / g); an empty tank stays at 0, never below.
TEST(quadruple_tank, TanksDrainByTorricelliAndNeverBelowZero) {
  const auto plant = MakePlant();
  const Eigen::Vector4d h0 = SteadyStateOf(*plant, V(3.0, 3.0));
  ASSERT_TRUE(plant->Reset(h0).ok());
  const double rate = ka[2] / kA[2] * std::sqrt(kG / 2);  // tank 3: no inflow with v2 = 0
  const double empty_s = std::sqrt(h0[2]) / rate;
  ASSERT_GT(empty_s, 10.0);
  ASSERT_TRUE(plant->Advance(V(0.0, 0.0), 10.0).ok());
  EXPECT_NEAR(plant->state()[2], std::pow(std::sqrt(h0[2]) - rate * 10.0, 2), 1e-9);
  for (int k = 0; k < 60; ++k) {
    ASSERT_TRUE(plant->Advance(V(0.0, 0.0), 10.0).ok());
    EXPECT_GE(plant->state().minCoeff(), 0.0) << "t = " << plant->time_s();
  }
  EXPECT_EQ(plant->state(), Eigen::Vector4d::Zero().eval()) << "all four tanks empty after 610 s without pumping";
  ASSERT_TRUE(plant->Advance(V(3.0, 3.0), 1.0).ok());  // and they fill again
  EXPECT_GT(plant->state().minCoeff(), 0.0);
}

TEST(quadruple_tank, OverflowIsRefusedAtRestAndStopsAdvance) {
  const auto plant = MakePlant();
  Eigen::VectorXd h;
  const PlantResult rest = plant->SteadyState(V(5.0, 5.0), &h);
  EXPECT_EQ(rest.status, PlantStatus::kNoSteadyState);
  EXPECT_TRUE(Contains(rest.message, "overflows tank 1"));
  ASSERT_TRUE(plant->Reset(SteadyStateOf(*plant, V(3.7, 3.7))).ok());
  const PlantResult r = plant->Advance(V(8.0, 8.0), 500.0);
  EXPECT_EQ(r.status, PlantStatus::kLeftDomain);
  EXPECT_TRUE(Contains(r.message, "overflowed (level_max_cm = 20 cm)"));
  EXPECT_GT(r.time_s, 0.0);
  EXPECT_LT(r.time_s, 500.0);
  EXPECT_GE(plant->state().maxCoeff(), 20.0);
}

TEST(quadruple_tank, ParametersChangeWhileItRunsAndBadOnesAreRefused) {
  const auto plant = MakePlant();
  EXPECT_DOUBLE_EQ(plant->Parameter("gamma1"), 0.70);
  ASSERT_TRUE(plant->SetParameter("gamma2", 0.34).ok());  // P+'s split of pump 2
  ASSERT_TRUE(plant->SetParameter("a3_cm2", 0.06).ok());
  // Tank 3 at rest: its outflow a3 √(2 g h3) equals its inflow (1 − γ2) k2 v2.
  const Eigen::Vector4d h = SteadyStateOf(*plant, V(2.0, 2.0));
  EXPECT_NEAR(h[2], std::pow((1 - 0.34) * 3.35 * 2.0 / 0.06, 2) / (2 * kG), 1e-12);
  const PlantResult out_of_range = plant->SetParameter("gamma2", 1.5);
  EXPECT_EQ(out_of_range.status, PlantStatus::kInvalidInput);
  EXPECT_TRUE(Contains(out_of_range.message, "gamma2 = 1.5 is outside its range [0, 1]"));
  EXPECT_DOUBLE_EQ(plant->Parameter("gamma2"), 0.34);  // unchanged
  // A nearly closed outlet is a change the plant takes; the tank then overflows, as it would.
  ASSERT_TRUE(plant->Reset(SteadyStateOf(*plant, V(3.0, 3.0))).ok());
  ASSERT_TRUE(plant->SetParameter("a1_cm2", 0.02).ok());
  Eigen::VectorXd rest;
  EXPECT_EQ(plant->SteadyState(V(3.0, 3.0), &rest).status, PlantStatus::kNoSteadyState);
  const PlantResult r = plant->Advance(V(3.0, 3.0), 2000.0);
  EXPECT_EQ(r.status, PlantStatus::kLeftDomain);
  EXPECT_TRUE(Contains(r.message, "tank 1 overflowed"));
  EXPECT_THROW(plant->Parameter("gamma3"), issmpc::InputError);
}

TEST(quadruple_tank, BadOptionsAndInputsAreRefusedWithTheReason) {
  EXPECT_TRUE(Contains(ErrorOf({{"valve_splits", "[0.5]"}}), "valve_splits has 1 entries; it needs 2"));
  EXPECT_TRUE(Contains(ErrorOf({{"tank_areas_cm2", "[28, 32, 28, 32, 1]"}}), "it needs 4 (one per tank)"));
  EXPECT_TRUE(Contains(ErrorOf({{"v_min_V", "[2, 2]"}, {"v_max_V", "[3, 1]"}}), "must be above v_min_V"));
  EXPECT_TRUE(Contains(ErrorOf({{"v_max_V", "[4, 4]"}}), "lower v_max_V by the factor"));
  EXPECT_TRUE(Contains(ErrorOf({{"operating_point", "P-"}}), "operating_point"));
  const auto plant = MakePlant();
  ASSERT_TRUE(plant->Reset(SteadyStateOf(*plant, V(3.0, 3.0))).ok());
  for (const Eigen::VectorXd& bad : {V(-0.1, 3.0), V(3.0, NAN), Eigen::VectorXd::Constant(1, 3.0).eval()}) {
    const PlantResult r = plant->Advance(bad, 1.0);
    EXPECT_EQ(r.status, PlantStatus::kInvalidInput) << r.message;
    EXPECT_FALSE(r.message.empty());
  }
  const PlantResult r = plant->Advance(V(-0.1, 3.0), 1.0);
  EXPECT_TRUE(Contains(r.message, "v1 = -0.1 V is not a pump voltage"));
}

}  // namespace
