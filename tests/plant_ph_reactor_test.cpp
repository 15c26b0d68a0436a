// Tests of the plant/ph_reactor plugin (Hall–Seborg pH reactor). Golden numbers come from
// docs/paper-notes.md#ph-wa3-sign to docs/paper-notes.md#ts-settling and from the paper's table "Nominal operating
// conditions"; the reference right-hand side and charge balance below are written out again from
// docs/paper-notes.md#ph-charge-balance and docs/paper-notes.md#ph-odes, independently of the plugin's code. The suite
// is named after the plugin (ph_reactor) so that `ctest -R ph` selects these tests.
#include <chrono>
#include <ctime>
#include <cmath>
#include <iostream>
#include <map>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "issmpc/error.h"
#include "issmpc/options.h"
#include "issmpc/plant.h"
#include "issmpc/rng.h"
#include "issmpc/simulation.h"
#include "test_util.h"
// The plugin's pure physics (header-only, no framework or CVODE dependency): tested directly.
#include "../plugins/plant/ph_reactor/ph_model.h"

namespace {

using issmpc::Plant;
using issmpc::PlantResult;
using issmpc::PlantStatus;

using issmpc::test::Contains;

std::unique_ptr<Plant> MakePlant() { return issmpc::test::BuildRegistry().CreateWithDefaults<Plant>("ph_reactor"); }
Eigen::VectorXd Q3(double q3) { return Eigen::VectorXd::Constant(1, q3); }

// ---- Independent reference model (docs/paper-notes.md#ph-wa3-sign to docs/paper-notes.md#ph-odes, table "Nominal
// operating conditions")
constexpr double kZ = 11.5, kCv4 = 4.59, kN = 0.607, kPk1 = 6.35, kPk2 = 10.25;
constexpr double kWa1 = 3e-3, kWb1 = 0.0, kWa2 = -0.03, kWb2 = 0.03, kWa3 = -3.05e-3, kWb3 = 5e-5;
constexpr double kQ1 = 16.6, kQ2 = 0.55, kA1 = 207.0;

// docs/paper-notes.md#ph-charge-balance: c(x, y) = x1 + 10^(y−14) − 10^(−y) + x2 (1 + 2·10^(y−pK2)) / (1 + 10^(pK1−y) +
// 10^(y−pK2)).
double RefCharge(double wa, double wb, double y) {
  return wa + std::pow(10.0, y - 14.0) - std::pow(10.0, -y) +
         wb * (1.0 + 2.0 * std::pow(10.0, y - kPk2)) / (1.0 + std::pow(10.0, kPk1 - y) + std::pow(10.0, y - kPk2));
}

// docs/paper-notes.md#ph-odes.
Eigen::Vector3d RefRhs(const Eigen::Vector3d& x, double q3) {
  const double v = kA1 * x[2];
  return {(kQ1 * (kWa1 - x[0]) + kQ2 * (kWa2 - x[0]) + q3 * (kWa3 - x[0])) / v,
          (kQ1 * (kWb1 - x[1]) + kQ2 * (kWb2 - x[1]) + q3 * (kWb3 - x[1])) / v,
          (kQ1 + kQ2 + q3 - kCv4 * std::pow(x[2] + kZ, kN)) / kA1};
}

// Classical fixed-step RK4 over `duration_s` with q3 held.
Eigen::Vector3d Rk4(Eigen::Vector3d x, double q3, double duration_s, double dt_s) {
  const int steps = static_cast<int>(std::lround(duration_s / dt_s));
  const double h = duration_s / steps;
  for (int i = 0; i < steps; ++i) {
    const Eigen::Vector3d k1 = RefRhs(x, q3);
    const Eigen::Vector3d k2 = RefRhs(x + 0.5 * h * k1, q3);
    const Eigen::Vector3d k3 = RefRhs(x + 0.5 * h * k2, q3);
    const Eigen::Vector3d k4 = RefRhs(x + h * k3, q3);
    x += h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4);
  }
  return x;
}

// pH by plain bisection on the reference charge balance (60 halvings of [−1, 15]: < 1e-16 pH).
double RefPh(double wa, double wb) {
  double lo = -1.0, hi = 15.0;
  for (int i = 0; i < 60; ++i) {
    const double mid = 0.5 * (lo + hi);
    (RefCharge(wa, wb, mid) < 0.0 ? lo : hi) = mid;
  }
  return 0.5 * (lo + hi);
}

Eigen::VectorXd SteadyStateOf(const Plant& plant, double q3) {
  Eigen::VectorXd x;
  const PlantResult r = plant.SteadyState(Q3(q3), &x);
  EXPECT_TRUE(r.ok()) << r.message;
  return x;
}

// ---- Registration and info -----------------------------------------------------------------
TEST(ph_reactor, RegisteredWithInfoAndDocumentedOptions) {
  auto& registry = issmpc::test::BuildRegistry();
  for (const auto& e : registry.load_errors()) std::cout << "plugin load error: " << e << "\n";
  ASSERT_TRUE(registry.Has(issmpc::PluginCategory::kPlant, "ph_reactor"));
  const auto& d = registry.Descriptor(issmpc::PluginCategory::kPlant, "ph_reactor");
  EXPECT_FALSE(d.description.empty());
  for (const auto& spec : d.options) EXPECT_FALSE(spec.doc.empty()) << spec.name;

  auto plant = MakePlant();
  ASSERT_TRUE(plant);
  EXPECT_EQ(plant->num_inputs(), 1);
  EXPECT_EQ(plant->num_outputs(), 1);
  EXPECT_EQ(plant->num_states(), 3);
  const auto& info = plant->info();
  EXPECT_EQ(info.input_names, std::vector<std::string>{"q3"});
  EXPECT_EQ(info.input_units, std::vector<std::string>{"mL/s"});
  EXPECT_EQ(info.output_names, std::vector<std::string>{"pH"});
  EXPECT_EQ(info.output_units, std::vector<std::string>{"pH"});
  EXPECT_EQ(info.state_names, (std::vector<std::string>{"W_a4", "W_b4", "h"}));
  // docs/paper-notes.md#ph-input-range: q3 in [12.5, 17] mL/s.
  ASSERT_EQ(info.input_min.size(), 1);
  ASSERT_EQ(info.input_max.size(), 1);
  EXPECT_DOUBLE_EQ(info.input_min[0], 12.5);
  EXPECT_DOUBLE_EQ(info.input_max[0], 17.0);
}

// ---- Steady state ------------------------------------------------------------------------------
// docs/paper-notes.md#ph-wa3-sign / paper table: q3 = 15.6 mL/s gives W_a4 = −4.36e−4 M, W_b4 = 5.28e−4 M,
// h = 13.96 cm, pH = 7.03.
TEST(ph_reactor, NominalSteadyStateMatchesErrata) {
  auto plant = MakePlant();
  const Eigen::VectorXd x = SteadyStateOf(*plant, 15.6);
  ASSERT_EQ(x.size(), 3);
  EXPECT_NEAR(x[0], -4.36e-4, 0.01e-4);
  EXPECT_NEAR(x[1], 5.28e-4, 0.01e-4);
  EXPECT_NEAR(x[2], 13.96, 0.02);
  const double ph = plant->OutputAt(x)[0];
  EXPECT_NEAR(ph, 7.03, 0.01);
  std::cout << "nominal steady state (q3 = 15.6 mL/s): W_a4 = " << x[0] << " M, W_b4 = " << x[1] << " M, h = " << x[2]
            << " cm, pH = " << ph << "\n";
  // It is an equilibrium of the reference equations, and the integrator stays on it.
  const Eigen::Vector3d f = RefRhs(x, 15.6);
  EXPECT_LT(std::fabs(f[0]), 1e-18);
  EXPECT_LT(std::fabs(f[1]), 1e-18);
  EXPECT_LT(std::fabs(f[2]), 1e-14);
  ASSERT_TRUE(plant->Reset(x).ok());
  const PlantResult r = plant->Advance(Q3(15.6), 1000.0);
  ASSERT_TRUE(r.ok()) << r.message;
  EXPECT_NEAR(plant->Output()[0], ph, 1e-9);
  EXPECT_NEAR(plant->state()[2], x[2], 1e-9);
}

TEST(ph_reactor, SteadyStatePhStrictlyIncreasingInQ3) {
  auto plant = MakePlant();
  double previous = -1e9;
  for (int i = 0; i <= 900; ++i) {  // 12.5 .. 17 mL/s in steps of 0.005 mL/s
    const double q3 = 12.5 + 0.005 * i;
    const double ph = plant->OutputAt(SteadyStateOf(*plant, q3))[0];
    ASSERT_GT(ph, previous) << "q3 = " << q3;
    previous = ph;
  }
  // docs/paper-notes.md#ph-input-range: the data set's range spans pH ≈ 5.9–9.2.
  const double ph_lo = plant->OutputAt(SteadyStateOf(*plant, 12.5))[0];
  const double ph_hi = plant->OutputAt(SteadyStateOf(*plant, 17.0))[0];
  std::cout << "steady-state pH: " << ph_lo << " at q3 = 12.5 mL/s, " << ph_hi << " at q3 = 17 mL/s\n";
  EXPECT_NEAR(ph_lo, 5.95, 0.02);
  // The plant's equations give 8.99 at 17 mL/s. The data set's "≈ 9.2" is the top of
  // the data set's *measured* pH (9.16 in Y_train, with noise); the authors' simulator reads about
  // 0.1 pH higher than these equations above pH 8 (see plant_ph_replay_test.cpp).
  EXPECT_NEAR(ph_hi, 8.99, 0.02);
}

// ---- Dynamics ---------------------------------------------------------------------------------
// docs/paper-notes.md#ts-settling: from the nominal steady state, q3 15.6 → 16.6 mL/s gives pH ≈ 8.23 after 600 s.
TEST(ph_reactor, StepResponseMatchesErrata) {
  auto plant = MakePlant();
  ASSERT_TRUE(plant->Reset(SteadyStateOf(*plant, 15.6)).ok());
  for (int k = 0; k < 60; ++k) {
    const PlantResult r = plant->Advance(Q3(16.6), 10.0);
    ASSERT_TRUE(r.ok()) << r.message;
  }
  EXPECT_NEAR(plant->time_s(), 600.0, 1e-9);
  const double ph_sampled = plant->Output()[0];
  std::cout << "step 15.6 -> 16.6 mL/s: pH after 600 s = " << ph_sampled << "\n";
  EXPECT_NEAR(ph_sampled, 8.23, 0.02);

  // One 600 s call and sixty 10 s calls integrate the same ODE.
  auto once = MakePlant();
  ASSERT_TRUE(once->Reset(SteadyStateOf(*once, 15.6)).ok());
  ASSERT_TRUE(once->Advance(Q3(16.6), 600.0).ok());
  EXPECT_NEAR(once->Output()[0], ph_sampled, 1e-6);
}

// CVODE (defaults: rtol 1e-8, atol 1e-12 M / 1e-8 cm) against fixed-step RK4 at dt = 0.05 s of the
// reference equations, over ten input levels of 200 s each, sampled at Ts = 10 s (CVODE restarts at
// every sample). Why these tolerances:
// - The reference is exact for this purpose: the fastest time constant is the mixing one,
//   A1·h/(q1 + q2 + q3) ≈ 85 s at h ≈ 14 cm (≈ 57 s at the last, shallow level), the level's is
//   ≈ 260 s, so RK4's global error at dt = 0.05 s is of order (dt/τ)^4 ≈ 1e-13 relative.
// - CVODE controls the *local* error per step to rtol·|x| + atol; its global error over a 10 s
//   sample is typically 10–100× that, i.e. up to ~1e-6 relative: W (≈ 5e-4 M) to ~5e-10 M, h to ~1e-5 cm.
// - The pH amplifies W errors most between pK1 and pK2 (pH 7.5–8.5), where the buffer is weak:
//   dpH/dW_a = 1/(∂c/∂y) ≈ 1/(ln10·W_b·F') ≈ 1.5e4 pH per M at W_b ≈ 5e-4 M, so 5e-10 M is ≈ 1e-5 pH.
// Tolerances: 2e-9 M on W, 1e-6 relative on h and 3e-5 pH: a few times those estimates, and still
// three orders below any modelling or Jacobian slip (those show up at 1e-2 pH and above) and four
// below the measurement noise (0.02 pH, docs/paper-notes.md#noise-variance).
// Both ways of handling the sample boundary are checked: restarting CVODE at every sample
// (reinit_every_sample: true) and restarting only where the input changes (the default).
std::unique_ptr<Plant> MakePlantWith(const std::string& key, const std::string& value) {
  auto& registry = issmpc::test::BuildRegistry();
  const auto& schema = registry.Descriptor(issmpc::PluginCategory::kPlant, "ph_reactor").options;
  issmpc::RawValue raw;
  raw.text = value;
  raw.location = "test";
  return registry.Create<Plant>("ph_reactor", issmpc::ParseOptions(schema, {{key, raw}}, "plant.options"));
}

class CvodeVsRk4 : public ::testing::TestWithParam<bool> {};

TEST_P(CvodeVsRk4, AgreeOverMultiLevelInput) {
  const bool reinit = GetParam();
  auto plant = MakePlantWith("reinit_every_sample", reinit ? "true" : "false");
  const Eigen::VectorXd x0 = SteadyStateOf(*plant, 15.6);
  ASSERT_TRUE(plant->Reset(x0).ok());
  Eigen::Vector3d ref = x0;
  // The last level, 3.5 mL/s, is just above the emptying limit (3.06 mL/s): the tank drains toward
  // a steady level of a few mm and W_a4 changes sign.
  const std::vector<double> levels = {16.6, 13.0, 16.9, 12.5, 17.0, 14.2, 15.1, 12.8, 16.3, 3.5};
  const double ts = 10.0;
  double max_ph_err = 0.0, max_w_err = 0.0, max_h_rel_err = 0.0;
  for (double q3 : levels) {
    for (int k = 0; k < 20; ++k) {  // 200 s per level
      const PlantResult r = plant->Advance(Q3(q3), ts);
      ASSERT_TRUE(r.ok()) << r.message;
      ref = Rk4(ref, q3, ts, 0.05);
      const Eigen::VectorXd& x = plant->state();
      max_w_err = std::max({max_w_err, std::fabs(x[0] - ref[0]), std::fabs(x[1] - ref[1])});
      max_h_rel_err = std::max(max_h_rel_err, std::fabs(x[2] - ref[2]) / ref[2]);
      max_ph_err = std::max(max_ph_err, std::fabs(plant->Output()[0] - RefPh(ref[0], ref[1])));
    }
  }
  std::cout << "CVODE (reinit_every_sample = " << reinit << ") vs RK4 (dt = 0.05 s) over " << levels.size() * 20
            << " samples: max |pH error| = " << max_ph_err << ", max |W error| = " << max_w_err
            << " M, max relative h error = " << max_h_rel_err << "\n";
  EXPECT_LT(max_ph_err, 3e-5);
  EXPECT_LT(max_w_err, 2e-9);
  EXPECT_LT(max_h_rel_err, 1e-6);
}
INSTANTIATE_TEST_SUITE_P(ph_reactor, CvodeVsRk4, ::testing::Bool(),
                         [](const ::testing::TestParamInfo<bool>& i) { return i.param ? "Reinit" : "Continue"; });

// ---- Charge balance root (docs/paper-notes.md#ph-charge-balance) -----------------------------------
TEST(ph_reactor, ChargeBalanceRootHasZeroResidualAndIsMonotone) {
  namespace ph = issmpc::ph;
  issmpc::Rng rng(20240611);
  for (int i = 0; i < 2000; ++i) {
    // States the reactor can reach: mixtures of the three streams (W_a in [−0.03, 3e−3] M,
    // W_b in [0, 0.03] M), sampled log-uniformly in magnitude to cover pH 2–12.
    const double wa = (rng.Uniform() < 0.5 ? -1.0 : 1.0) * std::pow(10.0, rng.Uniform(-7.0, -2.5));
    const double wb = rng.Uniform() < 0.1 ? 0.0 : std::pow(10.0, rng.Uniform(-6.0, -1.5));
    const ph::PhRoot root = ph::SolvePh(wa, wb, kPk1, kPk2);
    ASSERT_TRUE(root.bracketed);
    ASSERT_TRUE(std::isfinite(root.ph));
    EXPECT_LE(root.iterations, 60) << "wa = " << wa << ", wb = " << wb;
    // Residual ≈ 0: measured in pH units via the local slope, and against the plain bisection.
    const double c = RefCharge(wa, wb, root.ph);
    const double slope = ph::ChargeBalanceSlope(wb, root.ph, kPk1, kPk2);
    EXPECT_LT(std::fabs(c / slope), 1e-11) << "wa = " << wa << ", wb = " << wb;
    EXPECT_NEAR(root.ph, RefPh(wa, wb), 1e-10) << "wa = " << wa << ", wb = " << wb;
    // Sign change around the root: it is the unique crossing.
    EXPECT_LT(RefCharge(wa, wb, root.ph - 1e-6), 0.0);
    EXPECT_GT(RefCharge(wa, wb, root.ph + 1e-6), 0.0);
    // The plant's output is the same function of the state.
    auto plant = MakePlant();
    EXPECT_DOUBLE_EQ(plant->OutputAt(Eigen::Vector3d(wa, wb, 10.0))[0], root.ph);
  }
  // c is strictly increasing in y on the bracket (fine grid), for a few states.
  for (const Eigen::Vector2d& w : {Eigen::Vector2d(-4.36e-4, 5.28e-4), Eigen::Vector2d(3e-3, 0.0),
                                   Eigen::Vector2d(-0.03, 0.03), Eigen::Vector2d(1e-6, 1e-6)}) {
    double prev = -1e300;
    for (int i = 0; i <= 16000; ++i) {
      const double y = -1.0 + 1e-3 * i;
      const double c = ph::ChargeBalance(w[0], w[1], y, kPk1, kPk2);
      ASSERT_GT(c, prev) << "y = " << y;
      EXPECT_NEAR(c, RefCharge(w[0], w[1], y), 1e-12 * (1.0 + std::fabs(c)));
      prev = c;
    }
  }
  // More acid (larger W_a) lowers the pH; more buffer base pulls it toward neutral-basic.
  double prev_ph = 1e9;
  for (int i = 0; i <= 200; ++i) {
    const double wa = -2e-3 + 2e-5 * i;
    const double ph_now = ph::SolvePh(wa, 5.28e-4, kPk1, kPk2).ph;
    ASSERT_LT(ph_now, prev_ph) << "wa = " << wa;
    prev_ph = ph_now;
  }
  // Outside any reachable state (|W_a| ≈ 20 M) there is no root in [−1, 15]: flagged, not NaN.
  const ph::PhRoot none = ph::SolvePh(20.0, 0.0, kPk1, kPk2);
  EXPECT_FALSE(none.bracketed);
  EXPECT_DOUBLE_EQ(none.ph, ph::kPhLow);
  EXPECT_FALSE(ph::SolvePh(std::nan(""), 0.0, kPk1, kPk2).bracketed);
}

// ---- Bad input: a status and a message, never NaN, never a crash ------------------------------
TEST(ph_reactor, SteadyStateRejectsBadInputWithMessages) {
  auto plant = MakePlant();
  Eigen::VectorXd x;
  PlantResult r = plant->SteadyState(Q3(std::nan("")), &x);
  EXPECT_EQ(r.status, PlantStatus::kInvalidInput);
  EXPECT_FALSE(r.message.empty());
  r = plant->SteadyState(Q3(std::numeric_limits<double>::infinity()), &x);
  EXPECT_EQ(r.status, PlantStatus::kInvalidInput);
  EXPECT_FALSE(r.message.empty());

  r = plant->SteadyState(Q3(-1.0), &x);
  EXPECT_EQ(r.status, PlantStatus::kInvalidInput);
  EXPECT_TRUE(Contains(r.message, "q3 = -1 mL/s"));
  EXPECT_TRUE(Contains(r.message, "negative"));

  // C_v4·z^n = 4.59·11.5^0.607 = 20.21 mL/s; with q1 + q2 = 17.15 mL/s the limit is q3 > 3.06 mL/s.
  r = plant->SteadyState(Q3(2.0), &x);
  EXPECT_EQ(r.status, PlantStatus::kNoSteadyState);
  EXPECT_TRUE(Contains(r.message, "q3 = 2 mL/s empties the tank"));
  EXPECT_TRUE(Contains(r.message, "C_v4·z^n = 20.2"));
  EXPECT_TRUE(Contains(r.message, "q3 > 3.06"));
  std::cout << "message: " << r.message << "\n";
  // Just above the limit a (shallow) steady state exists.
  r = plant->SteadyState(Q3(3.1), &x);
  ASSERT_TRUE(r.ok()) << r.message;
  EXPECT_GT(x[2], 0.0);
  EXPECT_LT(x[2], 0.5);

  r = plant->SteadyState(Eigen::Vector2d(15.6, 1.0), &x);
  EXPECT_EQ(r.status, PlantStatus::kInvalidInput);
  EXPECT_FALSE(r.message.empty());
  r = plant->SteadyState(Eigen::VectorXd(), &x);
  EXPECT_EQ(r.status, PlantStatus::kInvalidInput);
}

TEST(ph_reactor, AdvanceRejectsBadInputAndKeepsState) {
  auto plant = MakePlant();
  const Eigen::VectorXd x0 = SteadyStateOf(*plant, 15.6);
  ASSERT_TRUE(plant->Reset(x0).ok());
  for (const Eigen::VectorXd& u : {Q3(std::nan("")), Q3(-std::numeric_limits<double>::infinity()), Q3(-0.5),
                                   Eigen::VectorXd(Eigen::Vector2d(15.6, 15.6)), Eigen::VectorXd()}) {
    const PlantResult r = plant->Advance(u, 10.0);
    EXPECT_EQ(r.status, PlantStatus::kInvalidInput) << r.message;
    EXPECT_FALSE(r.message.empty());
    EXPECT_TRUE(plant->state().isApprox(x0));
    EXPECT_DOUBLE_EQ(plant->time_s(), 0.0);
    EXPECT_TRUE(std::isfinite(plant->Output()[0]));
  }
  EXPECT_TRUE(Contains(plant->Advance(Q3(-0.5), 10.0).message, "negative"));
}

// q3 = 0: the inflow 17.15 mL/s is below C_v4·z^n = 20.21 mL/s, so the tank empties. The level
// equation does not involve W, so the emptying time follows from RK4 on h alone.
TEST(ph_reactor, AdvanceThatEmptiesTheTankNamesTheTime) {
  auto plant = MakePlant();
  const Eigen::VectorXd x0 = SteadyStateOf(*plant, 15.6);
  ASSERT_TRUE(plant->Reset(x0).ok());
  const PlantResult r = plant->Advance(Q3(0.0), 5000.0);
  ASSERT_EQ(r.status, PlantStatus::kLeftDomain) << r.message;
  std::cout << "message: " << r.message << "\n";
  EXPECT_TRUE(Contains(r.message, "empty"));
  EXPECT_TRUE(Contains(r.message, "t = "));
  EXPECT_TRUE(Contains(r.message, "h = "));
  EXPECT_TRUE(Contains(r.message, "q3 > 3.06"));

  // Reference emptying time: RK4 on dh/dt = (q1 + q2 − C_v4 (h + z)^n)/A1 until h = 0.
  double h = x0[2], t = 0.0;
  const double dt = 1e-3;
  auto f = [](double hh) { return (kQ1 + kQ2 - kCv4 * std::pow(hh + kZ, kN)) / kA1; };
  while (h > 0.0) {
    const double k1 = f(h), k2 = f(h + 0.5 * dt * k1), k3 = f(h + 0.5 * dt * k2), k4 = f(h + dt * k3);
    h += dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4);
    t += dt;
  }
  std::cout << "tank empties at t = " << r.time_s << " s (reference h = 0 at " << t << " s)\n";
  EXPECT_NEAR(r.time_s, t, 0.5);  // the plugin stops at h = 1e-3 cm, 0.07 s before h = 0
  EXPECT_TRUE(Contains(r.message, "t = " + std::to_string(static_cast<int>(r.time_s))));
  // The plant keeps the last good state and the failure time; nothing is NaN.
  EXPECT_NEAR(plant->time_s(), r.time_s, 1e-12);
  EXPECT_TRUE(plant->state().allFinite());
  EXPECT_GT(plant->state()[2], 0.0);
  EXPECT_LT(plant->state()[2], 1e-2);
  EXPECT_TRUE(std::isfinite(plant->Output()[0]));
  // W has relaxed toward the inflow mixture of q1 and q2 as the volume vanished.
  EXPECT_NEAR(plant->state()[0], (kQ1 * kWa1 + kQ2 * kWa2) / (kQ1 + kQ2), 1e-5);

  // Sampled: the run stops at the failing sample and reports it.
  auto sampled = MakePlant();
  ASSERT_TRUE(sampled->Reset(x0).ok());
  const issmpc::SampledRun run = issmpc::SimulateSampled(*sampled, Eigen::MatrixXd::Zero(200, 1), 10.0);
  EXPECT_EQ(run.result.status, PlantStatus::kLeftDomain);
  EXPECT_TRUE(Contains(run.result.message, "t = "));
  EXPECT_LT(run.samples_completed, 200);
  EXPECT_EQ(run.samples_completed, static_cast<int>(std::floor(r.time_s / 10.0)) + 1);
  EXPECT_TRUE(run.y_clean.topRows(run.samples_completed).allFinite());
}

TEST(ph_reactor, ResetToBadStateIsRejected) {
  auto plant = MakePlant();
  EXPECT_EQ(plant->Advance(Q3(15.6), 10.0).status, PlantStatus::kInvalidInput);  // no state yet
  EXPECT_EQ(plant->Reset(Eigen::Vector3d(std::nan(""), 0.0, 14.0)).status, PlantStatus::kInvalidInput);
  EXPECT_EQ(plant->Reset(Eigen::Vector2d(0.0, 14.0)).status, PlantStatus::kInvalidInput);
  EXPECT_THROW(plant->OutputAt(Eigen::Vector2d(0.0, 14.0)), std::invalid_argument);
  // A state with an empty tank is outside the domain: Advance says so instead of integrating.
  ASSERT_TRUE(plant->Reset(Eigen::Vector3d(-4e-4, 5e-4, 0.0)).ok());
  const PlantResult r = plant->Advance(Q3(15.6), 10.0);
  EXPECT_EQ(r.status, PlantStatus::kLeftDomain);
  EXPECT_TRUE(Contains(r.message, "empty"));
}

// A CVODE error flag is a status with the flag name, the time and the state; CVODE itself prints
// nothing (its message goes into the result).
TEST(ph_reactor, IntegratorFailureIsReportedNotPrinted) {
  auto& registry = issmpc::test::BuildRegistry();
  const auto& schema = registry.Descriptor(issmpc::PluginCategory::kPlant, "ph_reactor").options;
  issmpc::RawValue one;
  one.text = "1";
  one.location = "test";
  auto plant = registry.Create<Plant>("ph_reactor",
                                      issmpc::ParseOptions(schema, {{"max_steps_per_sample", one}}, "plant.options"));
  ASSERT_TRUE(plant->Reset(SteadyStateOf(*plant, 15.6)).ok());
  ::testing::internal::CaptureStderr();
  const PlantResult r = plant->Advance(Q3(16.6), 10.0);
  const std::string printed = ::testing::internal::GetCapturedStderr();
  EXPECT_EQ(r.status, PlantStatus::kIntegratorFailure);
  std::cout << "message: " << r.message << "\n";
  EXPECT_TRUE(Contains(r.message, "CV_TOO_MUCH_WORK"));
  EXPECT_TRUE(Contains(r.message, "t = "));
  EXPECT_TRUE(Contains(r.message, "h = "));
  EXPECT_TRUE(printed.empty()) << printed;
  EXPECT_TRUE(plant->state().allFinite());
  EXPECT_GT(plant->time_s(), 0.0);
  EXPECT_LT(plant->time_s(), 10.0);
  EXPECT_TRUE(std::isfinite(plant->Output()[0]));
}

// ---- Options -----------------------------------------------------------------------------------
issmpc::RawValue Raw(const std::string& text) {
  issmpc::RawValue v;
  v.text = text;
  v.location = "test";
  return v;
}

TEST(ph_reactor, OptionsOutOfRangeAreRejected) {
  const auto& schema = issmpc::test::BuildRegistry().Descriptor(issmpc::PluginCategory::kPlant, "ph_reactor").options;
  const std::vector<std::pair<std::string, std::string>> bad = {{"n", "3"},
                                                                {"n", "0"},
                                                                {"z_cm", "-1"},
                                                                {"a1_cm2", "0"},
                                                                {"rtol", "0"},
                                                                {"atol_w_M", "0"},
                                                                {"q3_min_mL_s", "-1"},
                                                                {"q2_mL_s", "-0.1"},
                                                                {"max_steps_per_sample", "0"},
                                                                {"cv4", "abc"}};
  for (const auto& [key, text] : bad) {
    try {
      issmpc::ParseOptions(schema, {{key, Raw(text)}}, "plant.options");
      ADD_FAILURE() << key << " = " << text << " was accepted";
    } catch (const issmpc::InputError& e) {
      EXPECT_TRUE(Contains(e.what(), key));
    }
  }
  EXPECT_THROW(issmpc::ParseOptions(schema, {{"q3_max", Raw("17")}}, "plant.options"), issmpc::InputError);
  // In-range values parse.
  const issmpc::Options ok = issmpc::ParseOptions(schema, {{"q2_mL_s", Raw("0.6")}}, "plant.options");
  EXPECT_DOUBLE_EQ(ok.GetDouble("q2_mL_s"), 0.6);
}

TEST(ph_reactor, InputRangeMustBeIncreasing) {
  auto& registry = issmpc::test::BuildRegistry();
  const auto& schema = registry.Descriptor(issmpc::PluginCategory::kPlant, "ph_reactor").options;
  for (const char* hi : {"12.5", "10"}) {
    const issmpc::Options o =
        issmpc::ParseOptions(schema, {{"q3_min_mL_s", Raw("12.5")}, {"q3_max_mL_s", Raw(hi)}}, "plant.options");
    try {
      registry.Create<Plant>("ph_reactor", o);
      ADD_FAILURE() << "q3_max_mL_s = " << hi << " was accepted";
    } catch (const issmpc::InputError& e) {
      EXPECT_TRUE(Contains(std::string(e.what()), "q3_max_mL_s"));
      EXPECT_TRUE(Contains(std::string(e.what()), "must be greater than q3_min_mL_s"));
    }
  }
  issmpc::Options o = issmpc::ParseOptions(schema, {{"pk1", Raw("11")}}, "plant.options");
  EXPECT_THROW(registry.Create<Plant>("ph_reactor", o), issmpc::InputError);
  // A custom range is reported in PlantInfo.
  o = issmpc::ParseOptions(schema, {{"q3_min_mL_s", Raw("10")}, {"q3_max_mL_s", Raw("20")}}, "plant.options");
  auto plant = registry.Create<Plant>("ph_reactor", o);
  EXPECT_DOUBLE_EQ(plant->info().input_min[0], 10.0);
  EXPECT_DOUBLE_EQ(plant->info().input_max[0], 20.0);
}

// ---- Performance -------------------------------------------------------------------------------
// 2000 samples at Ts = 10 s of a multi-level excitation (holds 30–100 samples, docs/paper-notes.md#mprs-holds), in
// both boundary modes. Wall and CPU time are printed; CPU time is what is bounded, since the wall
// time of a loaded machine says little.
TEST(ph_reactor, Simulates2000SamplesQuickly) {
  issmpc::Rng rng(7);
  Eigen::MatrixXd u(2000, 1);
  for (int k = 0; k < 2000;) {
    const double level = rng.Uniform(12.5, 17.0);
    const int hold = static_cast<int>(rng.UniformInt(30, 100));
    for (int j = 0; j < hold && k < 2000; ++j) u(k++, 0) = level;
  }
  Eigen::VectorXd y_continue;
  for (const char* reinit : {"false", "true"}) {
    auto plant = MakePlantWith("reinit_every_sample", reinit);
    ASSERT_TRUE(plant->Reset(SteadyStateOf(*plant, u(0, 0))).ok());
    const auto wall0 = std::chrono::steady_clock::now();
    const std::clock_t cpu0 = std::clock();
    const issmpc::SampledRun run = issmpc::SimulateSampled(*plant, u, 10.0);
    const double cpu_ms = 1e3 * static_cast<double>(std::clock() - cpu0) / CLOCKS_PER_SEC;
    const double wall_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - wall0).count();
    ASSERT_TRUE(run.result.ok()) << run.result.message;
    EXPECT_EQ(run.samples_completed, 2000);
    EXPECT_TRUE(run.y_clean.allFinite());
    std::cout << "2000 samples at Ts = 10 s (reinit_every_sample = " << reinit << "): " << cpu_ms << " ms CPU, "
              << wall_ms << " ms wall\n";
    ::testing::Test::RecordProperty(std::string("simulate_2000_samples_cpu_ms_reinit_") + reinit,
                                    std::to_string(cpu_ms));
    // Target < 100 ms in Release; the bound leaves room for Debug and sanitizer builds.
    EXPECT_LT(cpu_ms, 2000.0);
    if (y_continue.size() == 0) {
      y_continue = run.y_clean.col(0);
    } else {
      EXPECT_LT((run.y_clean.col(0) - y_continue).cwiseAbs().maxCoeff(), 3e-5);  // see CvodeVsRk4
    }
  }
}

// ---- Parameters that change while the plant runs (Plant::SetParameter) ------------------------------

/// The steady-state pH under constant q3.
double SteadyPh(const Plant& plant, double q3) {
  Eigen::VectorXd x;
  const PlantResult r = plant.SteadyState(Q3(q3), &x);
  EXPECT_TRUE(r.ok()) << r.message;
  return plant.OutputAt(x)[0];
}

/// The q3 whose steady pH is `ph` (bisection; the steady pH rises with q3 on the admissible range).
double Q3ForPh(const Plant& plant, double ph) {
  double lo = 12.5, hi = 17.0;
  for (int k = 0; k < 80; ++k) {
    const double mid = 0.5 * (lo + hi);
    (SteadyPh(plant, mid) < ph ? lo : hi) = mid;
  }
  return 0.5 * (lo + hi);
}

/// The reference steady pH (the mixing balance of docs/paper-notes.md#ph-odes at dW/dt = 0 and the
/// charge balance, by bisection) under q3 and buffer flow q2.
double RefSteadyPh(double q3, double q2) {
  const double q = kQ1 + q2 + q3;
  const double wa = (kQ1 * kWa1 + q2 * kWa2 + q3 * kWa3) / q, wb = (kQ1 * kWb1 + q2 * kWb2 + q3 * kWb3) / q;
  double lo = -1.0, hi = 15.0;
  for (int k = 0; k < 200; ++k) (RefCharge(wa, wb, 0.5 * (lo + hi)) < 0.0 ? lo : hi) = 0.5 * (lo + hi);
  return 0.5 * (lo + hi);
}

// A buffer-flow step q2 0.55 → 0.4 mL/s: the plant's new steady pH at the q3 of each of the paper's
// set-points is the reference model's; the shifts (printed) are 0.08 pH at pH 8 and grow towards the
// steep part of the titration curve (0.75 pH at pH 6). A plant advanced after the change settles at
// the new steady state.
TEST(PhReactorParameters, BufferFlowStepMovesTheSteadyPhAsTheReferenceModel) {
  const auto plant = MakePlant();
  ASSERT_EQ(plant->info().parameter_names.size(), 10u);
  EXPECT_EQ(plant->Parameter("q2_mL_s"), 0.55);
  auto changed = MakePlant();
  ASSERT_TRUE(changed->SetParameter("q2_mL_s", 0.4).ok());
  for (double ph : {7.0, 8.0, 6.5, 6.0, 7.5}) {
    const double q3 = Q3ForPh(*plant, ph);
    const double moved = SteadyPh(*changed, q3);
    EXPECT_NEAR(moved, RefSteadyPh(q3, 0.4), 1e-8) << ph;
    std::cout << "pH " << ph << ": q3 = " << q3 << " mL/s; after q2 0.55 -> 0.4 mL/s the steady pH is " << moved << " ("
              << moved - ph << ")\n";
  }
  Eigen::VectorXd x0;
  ASSERT_TRUE(plant->SteadyState(Q3(15.6), &x0).ok());
  ASSERT_TRUE(plant->Reset(x0).ok());
  ASSERT_TRUE(plant->SetParameter("q2_mL_s", 0.4).ok());
  EXPECT_EQ(plant->Parameter("q2_mL_s"), 0.4);
  ASSERT_TRUE(plant->Advance(Q3(15.6), 4000.0).ok());
  EXPECT_NEAR(plant->Output()[0], SteadyPh(*plant, 15.6), 1e-3);
  EXPECT_GT(std::fabs(plant->Output()[0] - plant->OutputAt(x0)[0]), 0.05);
}

TEST(PhReactorParameters, ValuesThePlantCannotRunWithAreRefusedAndLeaveItUnchanged) {
  const auto plant = MakePlant();
  auto refused = [&](const char* name, double value, const char* why) {
    const double before = plant->Parameter(name);
    const PlantResult r = plant->SetParameter(name, value);
    EXPECT_EQ(r.status, PlantStatus::kInvalidInput) << name << " = " << value;
    EXPECT_TRUE(Contains(r.message, why));
    EXPECT_EQ(plant->Parameter(name), before);
  };
  refused("q2_mL_s", std::nan(""), "must be finite");
  refused("q2_mL_s", -0.1, "outside its range [0, 10000]");
  refused("pk1", 11.0, "not below pk2");
  refused("q1_mL_s", 0.0, "empties the tank");  // 0 + 0.55 + 12.5 < C_v4·z^n ≈ 20.2 mL/s
  try {
    plant->Parameter("q2");
    ADD_FAILURE() << "an unknown parameter was read";
  } catch (const issmpc::InputError& e) {
    EXPECT_TRUE(Contains(e.what(), "no parameter 'q2'"));
    EXPECT_TRUE(Contains(e.what(), "q2_mL_s"));
  }
}

}  // namespace
