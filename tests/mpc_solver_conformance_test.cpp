// The mpc_solver conformance suite. The checks themselves — problems with KNOWN optima derived by
// hand, the paper's MPC on the certified fixture LSTM against a KKT-checked tight reference, starts,
// budgets, failures, reuse, the closed loop and the allocation claim — live in the library
// (framework/src/conformance/conformance_mpc_solver*.cpp, issmpc/conformance.h), so that
// `issmpc conformance mpc_solver NAME` runs exactly what this suite runs: here every check is one
// test per solver configuration of the build (every mpc_solver plugin, and ipopt and
// projected_newton once per Hessian option), run through RunConformance. Also here: deliberately
// wrong solvers that the checks must catch, the reference checked against the best of tight solves by
// every plugin, the seam's own contract (validation, projection, counting, final-point checks, no
// allocation) with a scripted fake solver, plugin-specific options, and two measurements
// (DISABLED_: run with --gtest_also_run_disabled_tests): Ipopt's warm-start tuning and per-plugin
// iterations and solve times.
#include <gtest/gtest.h>

#include <Eigen/Core>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <functional>
#include <limits>
#include <map>
#include <memory>
#include <set>
#include <stdexcept>
#include <string>
#include <vector>

#include "issmpc/conformance.h"
#include "issmpc/error.h"
#include "issmpc/mpc.h"
#include "issmpc/options.h"
#include "issmpc/plugin.h"
#include "solver_checks.h"  // framework-internal (framework/src/conformance): the checks' problems
#include "support/malloc_counter.h"
#include "test_util.h"

namespace issmpc {
namespace {

using namespace conformance;  // NOLINT(google-build-using-namespace): the problems and helpers of the checks
using test::CountAllocations;

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

// ---- the solvers under test -------------------------------------------------------------------------

struct SolverCase {
  std::string plugin;
  std::map<std::string, std::string> options;
  std::string label;  ///< for test names
};
// Printed by GoogleTest (and so in ctest's test list) instead of the struct's raw bytes.
void PrintTo(const SolverCase& c, std::ostream* os) { *os << c.label; }

RawValue Text(const std::string& v) {
  RawValue r;
  r.text = v;
  r.location = "test";
  return r;
}

std::unique_ptr<MpcSolver> MakeSolver(const std::string& plugin, const std::map<std::string, std::string>& options) {
  std::map<std::string, RawValue> raw;
  for (const auto& [k, v] : options) raw[k] = Text(v);
  const PluginDescriptor& d = test::BuildRegistry().Descriptor(PluginCategory::kMpcSolver, plugin);
  return test::BuildRegistry().Create<MpcSolver>(plugin, ParseOptions(d.options, raw, "mpc_solvers." + plugin));
}

/// Every mpc_solver plugin of the build with its defaults, and ipopt and projected_newton once per Hessian option.
std::vector<SolverCase> AllSolverCases() {
  std::vector<SolverCase> cases;
  for (const std::string& name : test::BuildRegistry().Names(PluginCategory::kMpcSolver)) {
    if (name == "ipopt") {
      for (const char* h : {"exact", "gauss_newton", "lbfgs"})
        cases.push_back({name, {{"hessian", h}}, name + "_" + h});
    } else if (name == "projected_newton") {
      for (const char* h : {"gauss_newton", "exact"}) cases.push_back({name, {{"hessian", h}}, name + "_" + h});
    } else {
      cases.push_back({name, {}, name});
    }
  }
  return cases;
}

long CountWithTheTestCounter(const std::function<void()>& f) { return CountAllocations(f); }

/// What the checks run on: a fresh solver of the case per make(), with this executable's counter.
CheckTarget Target(const SolverCase& c) {
  CheckTarget t;
  t.descriptor = &test::BuildRegistry().Descriptor(PluginCategory::kMpcSolver, c.plugin);
  t.make = [c]() -> std::unique_ptr<PluginObject> { return MakeSolver(c.plugin, c.options); };
  t.count_allocations = CountWithTheTestCounter;
  return t;
}

// ---- the library's checks, one test per check and solver case ----------------------------------------

struct CheckCase {
  SolverCase solver;
  std::string check;
};
void PrintTo(const CheckCase& c, std::ostream* os) { *os << c.solver.label << " " << c.check; }

std::vector<CheckCase> AllCheckCases() {
  std::vector<CheckCase> out;
  for (const SolverCase& s : AllSolverCases()) {
    for (const ConformanceCheck& c : ConformanceChecks(PluginCategory::kMpcSolver)) out.push_back({s, c.name});
  }
  return out;
}

class MpcSolverConformance : public ::testing::TestWithParam<CheckCase> {};

TEST_P(MpcSolverConformance, Check) {
  const CheckCase& p = GetParam();
  const ConformanceReport report =
      RunConformance(PluginCategory::kMpcSolver, p.solver.label, Target(p.solver), {p.check});
  ASSERT_EQ(report.checks.size(), 1u);
  const CheckResult& r = report.checks[0];
  std::printf("  %s %s: %s in %.3f s (%s)\n", p.solver.label.c_str(), r.name.c_str(), ToString(r.status), r.time_s,
              r.message.c_str());
  if (r.status == CheckStatus::kSkipped) GTEST_SKIP() << r.message;
  EXPECT_EQ(r.status, CheckStatus::kPassed) << r.message;
}

std::string CheckCaseName(const ::testing::TestParamInfo<CheckCase>& info) {
  return info.param.solver.label + "__" + info.param.check;
}

INSTANTIATE_TEST_SUITE_P(Plugins, MpcSolverConformance, ::testing::ValuesIn(AllCheckCases()), CheckCaseName);
GTEST_ALLOW_UNINSTANTIATED_PARAMETERIZED_TEST(MpcSolverConformance);

TEST(MpcSolverConformanceList, NamesAreUniqueSnakeCaseAndDescribed) {
  const auto& checks = ConformanceChecks(PluginCategory::kMpcSolver);
  ASSERT_GE(checks.size(), 22u);
  std::set<std::string> names;
  for (const ConformanceCheck& c : checks) {
    EXPECT_TRUE(names.insert(c.name).second) << "duplicate check " << c.name;
    EXPECT_EQ(c.name.find_first_not_of("abcdefghijklmnopqrstuvwxyz0123456789_"), std::string::npos) << c.name;
    EXPECT_FALSE(c.description.empty()) << c.name;
    EXPECT_TRUE(static_cast<bool>(c.run)) << c.name;
  }
}

// ---- options, the plugins of the build --------------------------------------------------------------

class MpcSolverOptions : public ::testing::TestWithParam<SolverCase> {};

TEST_P(MpcSolverOptions, UnknownOptionIsTheRegistrysError) {
  try {
    MakeSolver(GetParam().plugin, {{"no_such_option", "1"}});
    FAIL() << "an unknown option was accepted";
  } catch (const InputError& e) {
    const std::string msg = e.what();
    EXPECT_NE(msg.find("unknown key 'mpc_solvers." + GetParam().plugin + ".no_such_option'"), std::string::npos) << msg;
    EXPECT_NE(msg.find("allowed:"), std::string::npos) << msg;
  }
}

std::string CaseName(const ::testing::TestParamInfo<SolverCase>& info) { return info.param.label; }

INSTANTIATE_TEST_SUITE_P(Plugins, MpcSolverOptions, ::testing::ValuesIn(AllSolverCases()), CaseName);
GTEST_ALLOW_UNINSTANTIATED_PARAMETERIZED_TEST(MpcSolverOptions);

TEST(MpcSolverPlugins, InTreePluginsAreBuilt) {
  // The suite above is only as good as the set of plugins it finds.
  const std::vector<std::string> names = test::BuildRegistry().Names(PluginCategory::kMpcSolver);
  for (const char* expected : {"ceres", "ipopt", "nlopt", "projected_newton"}) {
    EXPECT_NE(std::find(names.begin(), names.end(), expected), names.end())
        << "mpc_solver plugin " << expected
        << " not built; load errors: " << ::testing::PrintToString(test::BuildRegistry().load_errors());
  }
}

TEST(MpcSolverPlugins, AllocationClaimsOfTheInTreeSolvers) {
  // The claim is what the check allocation_free_after_first_solve tests; projected_newton makes it.
  if (!test::BuildRegistry().Has(PluginCategory::kMpcSolver, "projected_newton")) GTEST_SKIP() << "not built";
  EXPECT_TRUE(test::BuildRegistry()
                  .Descriptor(PluginCategory::kMpcSolver, "projected_newton")
                  .allocation_free_after_first_solve);
}

// ---- the fixture MPC's reference ----------------------------------------------------------------------

TEST(MpcSolverConformanceReference, IsTheBestOfTightSolvesByEveryPlugin) {
  // Before the checks moved into the library, the reference was the best (lowest f) of tight solves
  // (tolerance 1e-13, 5000 iterations) by every plugin configuration of the build, from the plan ū.
  // The library computes it on its own (ReferenceMinimiser, independent of the plugins installed):
  // it must be at least as good as that best, within the checks' own margin "below the reference"
  // (1e-12 (1 + f)), and the same point.
  for (const auto& [from_ph, to_ph] : {std::pair{7.0, 7.5}, std::pair{6.0, 8.0}}) {
    SCOPED_TRACE(std::to_string(from_ph) + " -> " + std::to_string(to_ph));
    const MpcReference& ref = FixtureReference(from_ph, to_ph);
    auto p = FixtureProblem(from_ph, to_ph);
    MpcSolverBudget tight;
    tight.max_iterations = 5000;
    tight.max_time_s = 30;
    tight.tolerance = 1e-13;
    double best_f = std::numeric_limits<double>::infinity();
    Eigen::VectorXd best_z;
    std::string by;
    for (const SolverCase& c : AllSolverCases()) {
      MpcSolveResult r;
      MakeSolver(c.plugin, c.options)->Solve(*p, ref.u_bar_plan, tight, &r);
      if (r.z.size() == p->num_variables() && std::isfinite(r.objective) && r.objective < best_f) {
        best_f = r.objective;
        best_z = r.z;
        by = c.label + " (" + ToString(r.status) + ")";
      }
    }
    ASSERT_EQ(best_z.size(), 10) << "no plugin's tight solve succeeded";
    ASSERT_EQ(ref.z.size(), 10);
    std::printf(
        "  pH %.1f -> %.1f: library reference f = %.15g (KKT residual %.1e, %s); best plugin f = %.15g by %s; "
        "|z - z_best| = %.1e\n",
        from_ph, to_ph, ref.f, ref.kkt, ref.by.c_str(), best_f, by.c_str(), (ref.z - best_z).lpNorm<Eigen::Infinity>());
    EXPECT_LT(ref.kkt, 1e-6);
    EXPECT_LE(ref.f - best_f, 1e-12 * (1 + best_f)) << "the library's reference is worse than " << by;
    EXPECT_LE((ref.z - best_z).lpNorm<Eigen::Infinity>(), 1e-6) << "another point than " << by;
  }
}

// ---- deliberately wrong solvers: the checks must catch them ----------------------------------------------

/// A few fixed-step projected-gradient steps, then "solved": off the optimum (kSolvedEarly), or at a
/// point 0.5 above every upper bound (kOutOfBounds), which the seam turns into numerical_failure.
class WrongSolver final : public MpcSolver {
 public:
  enum class Defect { kSolvedEarly, kOutOfBounds, kIgnoresConstraints };
  explicit WrongSolver(Defect defect) : defect_(defect) {}

 private:
  // kIgnoresConstraints: says it takes general constraints, then minimises as if there were none.
  std::string DoCheckConstraintSupport(int) const override {
    return defect_ == Defect::kIgnoresConstraints ? "" : "bound constraints only (wrong solver)";
  }
  void DoSolve(MpcNlp& nlp, const MpcSolverBudget&, MpcSolveResult* r) override {
    Eigen::VectorXd g(r->z.size());
    for (int k = 0; k < 3; ++k) {
      nlp.Cost(r->z.data(), g.data());
      r->z = (r->z - 0.01 * g).cwiseMax(nlp.lower()).cwiseMin(nlp.upper());
    }
    if (defect_ == Defect::kOutOfBounds) r->z = nlp.upper().array() + 0.5;
    if (defect_ == Defect::kIgnoresConstraints && nlp.num_constraints() > 0) {
      r->z = Vec({0.5, 0.5, 0});  // problem (f)'s unconstrained minimiser, which violates z1 + z2 <= 0.4
    }
    r->status = MpcSolveStatus::kSolved;
    r->message = "wrong on purpose";
    r->iterations = 3;
  }
  Defect defect_;
};

ConformanceReport RunOnWrongSolver(WrongSolver::Defect defect, const std::string& name) {
  PluginDescriptor descriptor;
  descriptor.category = PluginCategory::kMpcSolver;
  descriptor.name = name;
  CheckTarget t;
  t.descriptor = &descriptor;
  t.make = [defect]() -> std::unique_ptr<PluginObject> { return std::make_unique<WrongSolver>(defect); };
  const ConformanceReport report = RunConformance(PluginCategory::kMpcSolver, name, t);
  std::printf("%s", FormatReport(report).c_str());
  return report;
}

const CheckResult& Find(const ConformanceReport& report, const std::string& name) {
  for (const CheckResult& c : report.checks) {
    if (c.name == name) return c;
  }
  throw std::logic_error("no check " + name);
}

TEST(MpcSolverConformanceCatches, SolvedOffTheOptimum) {
  const ConformanceReport report = RunOnWrongSolver(WrongSolver::Defect::kSolvedEarly, "wrong_solved_early");
  EXPECT_FALSE(report.passed());
  for (const char* name :
       {"convex_interior_optimum", "convex_active_bounds_separable_is_projection", "convex_active_bound_coupled",
        "fixed_variable", "rosenbrock_interior_optimum", "rosenbrock_active_bound", "mpc_shaped_interior",
        "mpc_shaped_saturated", "fixture_mpc_set_point_inside_the_range", "fixture_mpc_set_point_needing_saturation",
        "start_outside_bounds_is_projected", "one_iteration_budget_is_iteration_limit"}) {
    const CheckResult& c = Find(report, name);
    EXPECT_EQ(c.status, CheckStatus::kFailed) << name << ": " << c.message;
  }
  EXPECT_NE(Find(report, "convex_interior_optimum").message.find("not the optimum"), std::string::npos);
  // What the seam guarantees holds for it too.
  for (const char* name : {"wrong_size_start_is_invalid_input", "non_finite_start_is_invalid_input",
                           "exception_from_the_nlp_is_failed_with_its_message"}) {
    EXPECT_EQ(Find(report, name).status, CheckStatus::kPassed) << name << ": " << Find(report, name).message;
  }
  EXPECT_EQ(Find(report, "allocation_free_after_first_solve").status, CheckStatus::kSkipped);
}

// A solver that claims constraints but ignores them: the seam finds the violated constraint
// (numerical_failure with the amount) and the known-optimum check fails.
TEST(MpcSolverConformanceCatches, IgnoredConstraints) {
  const ConformanceReport report =
      RunOnWrongSolver(WrongSolver::Defect::kIgnoresConstraints, "wrong_ignores_constraints");
  const CheckResult& c = Find(report, "linear_constraint_active");
  EXPECT_EQ(c.status, CheckStatus::kFailed) << c.message;
  EXPECT_NE(c.message.find("violates a constraint by 0.6"), std::string::npos) << c.message;
  // A bound-only solver refuses problem (f) and passes the check.
  const ConformanceReport bound_only = RunOnWrongSolver(WrongSolver::Defect::kOutOfBounds, "wrong_bound_only");
  EXPECT_EQ(Find(bound_only, "linear_constraint_active").status, CheckStatus::kPassed)
      << Find(bound_only, "linear_constraint_active").message;
}

TEST(MpcSolverConformanceCatches, PointsOutsideTheBounds) {
  const ConformanceReport report = RunOnWrongSolver(WrongSolver::Defect::kOutOfBounds, "wrong_out_of_bounds");
  EXPECT_FALSE(report.passed());
  for (const char* name :
       {"convex_interior_optimum", "convex_active_bound_coupled", "rosenbrock_active_bound", "mpc_shaped_saturated",
        "fixture_mpc_set_point_needing_saturation", "warm_start_at_optimum_converges_in_few_iterations",
        "fixture_closed_loop_warm_starts_are_usable"}) {
    const CheckResult& c = Find(report, name);
    EXPECT_EQ(c.status, CheckStatus::kFailed) << name << ": " << c.message;
  }
  const std::string msg = Find(report, "convex_interior_optimum").message;
  EXPECT_NE(msg.find("numerical_failure"), std::string::npos) << msg;
  EXPECT_NE(msg.find("violates upper bound"), std::string::npos) << msg;
}

TEST(MpcSolverConformanceCatches, AFalseAllocationClaim) {
  // A solver that claims allocation-free solves but builds a fresh vector on every one.
  class Allocating final : public MpcSolver {
    void DoSolve(MpcNlp& nlp, const MpcSolverBudget&, MpcSolveResult* r) override {
      const Eigen::VectorXd fresh = nlp.upper();
      r->z = fresh;
      r->status = MpcSolveStatus::kSolved;
      r->message = "at the upper bounds";
      r->iterations = 1;
    }
  };
  PluginDescriptor d;
  d.category = PluginCategory::kMpcSolver;
  d.name = "allocating";
  d.allocation_free_after_first_solve = true;
  CheckTarget t;
  t.descriptor = &d;
  t.make = []() -> std::unique_ptr<PluginObject> { return std::make_unique<Allocating>(); };
  // Without a counter the check is skipped and says why.
  CheckResult r =
      RunConformance(PluginCategory::kMpcSolver, "allocating", t, {"allocation_free_after_first_solve"}).checks[0];
  EXPECT_EQ(r.status, CheckStatus::kSkipped);
  EXPECT_NE(r.message.find("no allocation counter installed"), std::string::npos) << r.message;
  t.count_allocations = CountWithTheTestCounter;
  if (CountAllocations([] {}) < 0) GTEST_SKIP() << "no allocation counter in this build";
  r = RunConformance(PluginCategory::kMpcSolver, "allocating", t, {"allocation_free_after_first_solve"}).checks[0];
  EXPECT_EQ(r.status, CheckStatus::kFailed) << r.message;
  EXPECT_NE(r.message.find("allocated"), std::string::npos) << r.message;
}

// ---- measurements (run with --gtest_also_run_disabled_tests; each prints its numbers) -------------

/// Warm starts as the controller makes them: a closed loop of the linear MPC (d) for 15 steps from
/// x(0) = −2 (saturating at first), each solve warm-started from the shifted previous plan
/// [u(1), …, u(N−1), u(N−1)], plus the three warm starts at a known optimum. Returns the total
/// iterations (and counts unusable solves).
int WarmStartWorkload(MpcSolver& solver, int* unusable, double* max_error) {
  MpcSolverBudget budget = Roomy();
  budget.tolerance = 1e-8;  // the scenario default
  int total = 0;
  *unusable = 0;
  *max_error = 0;
  MpcSolveResult r;
  for (const double u_bar : {0.25, 1.5}) {
    LinearMpc nlp(u_bar, -2.0);
    Eigen::VectorXd plan = Eigen::VectorXd::Zero(LinearMpc::kN);
    for (int k = 0; k < 15; ++k) {
      solver.Solve(nlp, plan, budget, &r);
      total += r.iterations;
      if (!r.usable()) ++*unusable;
      plan.head(LinearMpc::kN - 1) = r.z.tail(LinearMpc::kN - 1);
      plan[LinearMpc::kN - 1] = r.z[LinearMpc::kN - 1];
      nlp.Advance(r.z[0]);
    }
  }
  auto a = ConvexInterior();
  auto b = ConvexCoupledActive();
  auto d = LinearMpcSaturated();
  const std::pair<SumOfSquaresNlp*, Eigen::VectorXd> at_optimum[] = {
      {a.get(), Vec({0.3, -0.2, 0.5})}, {b.get(), Vec({1, 0, 0.2})}, {d.get(), Eigen::VectorXd::Ones(LinearMpc::kN)}};
  for (const auto& [nlp, z_star] : at_optimum) {
    solver.Solve(*nlp, z_star, budget, &r);
    total += r.iterations;
    if (!r.usable()) ++*unusable;
    *max_error = std::max(*max_error, (r.z - z_star).lpNorm<Eigen::Infinity>());
  }
  return total;
}

/// One row of the Ipopt warm-start table: the linear workload and the fixture's closed loop (15
/// steps per set-point, 60 solves).
void IpoptTuningRow(const std::map<std::string, std::string>& options, const char* label) {
  auto solver = MakeSolver("ipopt", options);
  int unusable;
  double err;
  const int it = WarmStartWorkload(*solver, &unusable, &err);
  MpcSolverBudget budget;
  budget.max_time_s = 10;
  const ClosedLoopStats st = ClosedLoop(*solver, budget, 15);
  double total_time = 0;
  for (double t : st.solve_times_s) total_time += t;
  std::printf("%-44s | %6d %3d %8.1e | %6d %4d %8.2f %14.9f\n", label, it, unusable, err, st.iterations, st.fallbacks,
              1e3 * total_time, st.sum_objective);
}

TEST(MpcSolverMeasurement, DISABLED_IpoptWarmStartTuning) {
  if (!test::BuildRegistry().Has(PluginCategory::kMpcSolver, "ipopt")) GTEST_SKIP() << "ipopt not built";
  std::printf("%-44s | %6s %3s %8s | %6s %4s %8s %14s\n", "ipopt options", "iters", "bad", "max_err", "iters", "fall",
              "time_ms", "sum J");
  for (const char* hessian : {"exact", "lbfgs"}) {
    IpoptTuningRow({{"hessian", hessian}, {"warm_start", "false"}}, (std::string(hessian) + " cold").c_str());
    for (const char* push : {"1e-2", "1e-4", "1e-6", "1e-8"}) {
      for (const char* mult : {"1e-3", "1e-6"}) {
        for (const char* mu : {"1e-1", "1e-2", "1e-4", "1e-6"}) {
          for (const char* strategy : {"monotone", "adaptive"}) {
            const std::string label =
                std::string(hessian) + " push " + push + " mult " + mult + " mu " + mu + " " + strategy;
            IpoptTuningRow({{"hessian", hessian},
                            {"warm_start_bound_push", push},
                            {"warm_start_mult_bound_push", mult},
                            {"mu_init", mu},
                            {"mu_strategy", strategy}},
                           label.c_str());
          }
        }
      }
    }
  }
}

TEST(MpcSolverMeasurement, DISABLED_IterationsAndSolveTimes) {
  // Per solver configuration and problem: 21 solves from the same start on one plugin instance
  // (the first included), median and minimum wall time of DoSolve, iterations (identical in every
  // repeat: the solvers are deterministic).
  constexpr int kRepeats = 21;
  struct Problem {
    const char* name;
    std::function<std::unique_ptr<MpcNlp>()> make;
    Eigen::VectorXd z0;
  };
  const Eigen::VectorXd zero3 = Eigen::VectorXd::Zero(3), zero10 = Eigen::VectorXd::Zero(10);
  const std::vector<Problem> problems = {
      {"a_convex_interior", [] { return std::unique_ptr<MpcNlp>(ConvexInterior()); }, zero3},
      {"b1_separable_active", [] { return std::unique_ptr<MpcNlp>(ConvexSeparableActive()); }, zero3},
      {"b2_coupled_active", [] { return std::unique_ptr<MpcNlp>(ConvexCoupledActive()); }, zero3},
      {"b3_fixed_variable", [] { return std::unique_ptr<MpcNlp>(ConvexFixedVariable()); }, Vec({0.5, 0.5, 0.7})},
      {"c1_rosenbrock", [] { return std::unique_ptr<MpcNlp>(RosenbrockInterior()); }, Vec({-1.2, 1})},
      {"c2_rosenbrock_active", [] { return std::unique_ptr<MpcNlp>(RosenbrockActive()); }, Vec({-1.2, 1})},
      {"d1_linear_mpc", [] { return std::unique_ptr<MpcNlp>(LinearMpcInterior()); }, zero10},
      {"d2_linear_mpc_saturated", [] { return std::unique_ptr<MpcNlp>(LinearMpcSaturated()); }, zero10},
      {"e1_lstm_mpc_7_to_7.5", [] { return std::unique_ptr<MpcNlp>(FixtureProblem(7.0, 7.5)); },
       FixtureReference(7.0, 7.5).u_bar_plan},
      {"e2_lstm_mpc_6_to_8", [] { return std::unique_ptr<MpcNlp>(FixtureProblem(6.0, 8.0)); },
       FixtureReference(6.0, 8.0).u_bar_plan},
  };
  std::printf("%-20s %-24s %6s %6s %10s %10s %7s %-18s\n", "solver", "problem", "iters", "evals", "median_ms", "min_ms",
              "mallocs", "status");
  for (const SolverCase& c : AllSolverCases()) {
    auto solver = MakeSolver(c.plugin, c.options);
    for (const Problem& pr : problems) {
      auto nlp = pr.make();
      std::vector<double> times;
      MpcSolveResult r;
      long allocations = 0;
      for (int k = 0; k < kRepeats; ++k) {
        const MpcSolverBudget budget;
        if (k == kRepeats - 1) {
          allocations = CountAllocations([&] { solver->Solve(*nlp, pr.z0, budget, &r); });
        } else {
          solver->Solve(*nlp, pr.z0, budget, &r);
        }
        times.push_back(r.solve_time_s);
      }
      std::printf("%-20s %-24s %6d %6d %10.3f %10.3f %7ld %-18s\n", c.label.c_str(), pr.name, r.iterations,
                  r.cost_evaluations, 1e3 * Median(times), 1e3 * *std::min_element(times.begin(), times.end()),
                  allocations, ToString(r.status));
    }
    MpcSolverBudget budget;
    budget.max_time_s = 10;
    const ClosedLoopStats st = ClosedLoop(*solver, budget, 15);
    std::printf("%-20s %-24s %6.0f %6s %10.3f %10.3f fallbacks %d\n", c.label.c_str(), "closed_loop_60_steps",
                Median(st.iterations_per_solve), "-", 1e3 * Median(st.solve_times_s),
                1e3 * *std::min_element(st.solve_times_s.begin(), st.solve_times_s.end()), st.fallbacks);
  }
}

// ---- plugin-specific options ------------------------------------------------------------------------

TEST(MpcSolverNlopt, EveryAllowedAlgorithmSolvesTheConvexProblems) {
  if (!test::BuildRegistry().Has(PluginCategory::kMpcSolver, "nlopt")) GTEST_SKIP() << "nlopt not built";
  const PluginDescriptor& d = test::BuildRegistry().Descriptor(PluginCategory::kMpcSolver, "nlopt");
  const auto spec =
      std::find_if(d.options.begin(), d.options.end(), [](const OptionSpec& o) { return o.name == "algorithm"; });
  ASSERT_NE(spec, d.options.end());
  ASSERT_GE(spec->choices.size(), 5u);
  MpcSolverBudget budget = Roomy();
  budget.max_iterations = 5000;  // MMA/CCSAQ converge slowly, counted in evaluations
  for (const std::string& algorithm : spec->choices) {
    auto solver = MakeSolver("nlopt", {{"algorithm", algorithm}});
    auto interior = ConvexInterior();
    auto active = ConvexCoupledActive();
    MpcSolveResult r;
    solver->Solve(*interior, Eigen::VectorXd::Zero(3), budget, &r);
    EXPECT_TRUE(r.usable()) << algorithm << ": " << r.message;
    EXPECT_LE((r.z - Vec({0.3, -0.2, 0.5})).lpNorm<Eigen::Infinity>(), 1e-4) << algorithm << ": " << r.message;
    solver->Solve(*active, Eigen::VectorXd::Zero(3), budget, &r);
    EXPECT_TRUE(r.usable()) << algorithm << ": " << r.message;
    EXPECT_LE((r.z - Vec({1, 0, 0.2})).lpNorm<Eigen::Infinity>(), 1e-4) << algorithm << ": " << r.message;
  }
}

TEST(MpcSolverNlopt, DerivativeFreeAlgorithmIsRefusedWithTheAllowedList) {
  if (!test::BuildRegistry().Has(PluginCategory::kMpcSolver, "nlopt")) GTEST_SKIP() << "nlopt not built";
  for (const char* bad : {"LN_COBYLA", "GN_DIRECT", "LD_AUGLAG", "LD_SLSQPP"}) {
    try {
      MakeSolver("nlopt", {{"algorithm", bad}});
      FAIL() << bad << " was accepted";
    } catch (const InputError& e) {
      const std::string msg = e.what();
      EXPECT_NE(msg.find(std::string("unknown value '") + bad + "'"), std::string::npos) << msg;
      EXPECT_NE(msg.find("LD_SLSQP"), std::string::npos) << msg;
      EXPECT_NE(msg.find("LD_MMA"), std::string::npos) << msg;
    }
  }
}

TEST(MpcSolverCeres, ActiveSetNeedsItsRounds) {
  // Problem (b2) needs a second round (z₁ held at its upper bound, then z₂, z₃ solved): one round is
  // not enough and says so; the default settles at the derived optimum (1, 0, 0.2).
  if (!test::BuildRegistry().Has(PluginCategory::kMpcSolver, "ceres")) GTEST_SKIP() << "ceres not built";
  auto nlp = ConvexCoupledActive();
  MpcSolveResult r;
  MakeSolver("ceres", {{"max_active_set_rounds", "1"}})->Solve(*nlp, Eigen::VectorXd::Zero(3), Roomy(), &r);
  EXPECT_EQ(r.status, MpcSolveStatus::kIterationLimit) << r.message;
  EXPECT_NE(r.message.find("the active set still changed after max_active_set_rounds"), std::string::npos) << r.message;
  MakeSolver("ceres", {})->Solve(*nlp, Eigen::VectorXd::Zero(3), Roomy(), &r);
  EXPECT_EQ(r.status, MpcSolveStatus::kSolved) << r.message;
  EXPECT_LE((r.z - Vec({1, 0, 0.2})).lpNorm<Eigen::Infinity>(), kZTol) << r.message;
  EXPECT_NE(r.message.find("1 held at bounds"), std::string::npos) << r.message;
}

TEST(MpcSolverIpopt, UnknownHessianChoiceIsRefused) {
  if (!test::BuildRegistry().Has(PluginCategory::kMpcSolver, "ipopt")) GTEST_SKIP() << "ipopt not built";
  try {
    MakeSolver("ipopt", {{"hessian", "bfgs"}});
    FAIL() << "hessian = bfgs was accepted";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("exact, gauss_newton, lbfgs"), std::string::npos) << e.what();
  }
}

// ---- the seam, with a scripted solver -------------------------------------------------------------

class ScriptedSolver final : public MpcSolver {
 public:
  std::function<void(MpcNlp&, const MpcSolverBudget&, MpcSolveResult*)> script;
  int calls = 0;
  Eigen::VectorXd z_on_entry;

 private:
  void DoSolve(MpcNlp& nlp, const MpcSolverBudget& budget, MpcSolveResult* result) override {
    ++calls;
    z_on_entry = result->z;
    script(nlp, budget, result);
  }
};

void Succeed(MpcSolveResult* r, const Eigen::VectorXd& z) {
  r->z = z;
  r->status = MpcSolveStatus::kSolved;
  r->message = "scripted";
  r->iterations = 3;
}

TEST(MpcSolverSeam, ProjectsTheStartAndReEvaluatesTheObjective) {
  auto nlp = ConvexInterior();
  ScriptedSolver s;
  MpcSolveResult r;
  r.objective = 123;  // stale values from an earlier solve are overwritten
  r.cost_evaluations = 99;
  s.script = [](MpcNlp& nlp, const MpcSolverBudget&, MpcSolveResult* r) {
    Eigen::VectorXd res(5);
    nlp.Cost(r->z.data(), nullptr);  // two counted evaluations
    nlp.Residuals(r->z.data(), res.data(), nullptr);
    Succeed(r, Vec({0.3, -0.2, 0.5}));
  };
  s.Solve(*nlp, Vec({2, -3, 0.25}), MpcSolverBudget{}, &r);
  EXPECT_EQ(s.z_on_entry, Vec({1, -1, 0.25}));
  EXPECT_EQ(r.status, MpcSolveStatus::kSolved);
  EXPECT_EQ(r.cost_evaluations, 2);
  EXPECT_EQ(r.iterations, 3);
  EXPECT_NEAR(r.objective, 0.08, 1e-15);  // f(z*) = ‖e‖², problem (a)
  EXPECT_GE(r.solve_time_s, 0.0);
}

TEST(MpcSolverSeam, InvalidInputsNeverReachThePlugin) {
  auto nlp = ConvexInterior();
  ScriptedSolver s;
  s.script = [](MpcNlp&, const MpcSolverBudget&, MpcSolveResult* r) { Succeed(r, Eigen::VectorXd::Zero(3)); };
  MpcSolveResult r;
  struct Case {
    Eigen::VectorXd z0;
    MpcSolverBudget budget;
    std::string expected;
  };
  MpcSolverBudget zero_iterations, zero_time, nan_tolerance, inf_time;
  zero_iterations.max_iterations = 0;
  zero_time.max_time_s = 0;
  nan_tolerance.tolerance = kNaN;
  inf_time.max_time_s = std::numeric_limits<double>::infinity();
  const std::vector<Case> cases = {
      {Eigen::VectorXd::Zero(4), {}, "the start z0 has 4 entries; the NLP has 3 variables"},
      {Vec({0, std::numeric_limits<double>::infinity(), 0}), {}, "entry 1 is inf"},
      {Eigen::VectorXd::Zero(3), zero_iterations, "max_iterations must be an integer >= 1, got 0"},
      {Eigen::VectorXd::Zero(3), zero_time, "max_time_s must be a finite number > 0"},
      {Eigen::VectorXd::Zero(3), inf_time, "max_time_s must be a finite number > 0"},
      {Eigen::VectorXd::Zero(3), nan_tolerance, "tolerance must be a finite number > 0, got nan"},
  };
  for (const Case& c : cases) {
    s.Solve(*nlp, c.z0, c.budget, &r);
    EXPECT_EQ(r.status, MpcSolveStatus::kInvalidInput) << c.expected;
    EXPECT_NE(r.message.find(c.expected), std::string::npos) << r.message;
  }
  // Bad bounds of the NLP itself.
  nlp->set_bounds(Vec({-1, 1, -1}), Vec({1, 0, 1}));
  s.Solve(*nlp, Eigen::VectorXd::Zero(3), MpcSolverBudget{}, &r);
  EXPECT_EQ(r.status, MpcSolveStatus::kInvalidInput);
  EXPECT_NE(r.message.find("bound 1 is empty: lower 1 > upper 0"), std::string::npos) << r.message;
  nlp->set_bounds(Vec({-1, -1, -kNaN}), Vec({1, 1, 1}));
  s.Solve(*nlp, Eigen::VectorXd::Zero(3), MpcSolverBudget{}, &r);
  EXPECT_EQ(r.status, MpcSolveStatus::kInvalidInput);
  EXPECT_NE(r.message.find("bound 2 is not finite"), std::string::npos) << r.message;
  nlp->set_bounds(Eigen::VectorXd::Constant(2, -1), Eigen::VectorXd::Constant(3, 1));
  s.Solve(*nlp, Eigen::VectorXd::Zero(3), MpcSolverBudget{}, &r);
  EXPECT_EQ(r.status, MpcSolveStatus::kInvalidInput);
  EXPECT_NE(r.message.find("2 (lower) and 3 (upper) entries"), std::string::npos) << r.message;

  EXPECT_EQ(s.calls, 0);
  EXPECT_EQ(nlp->calls, 0);
  EXPECT_THROW(s.Solve(*nlp, Eigen::VectorXd::Zero(3), MpcSolverBudget{}, nullptr), std::invalid_argument);
}

TEST(MpcSolverSeam, ChecksTheFinalPoint) {
  auto nlp = ConvexInterior();
  ScriptedSolver s;
  MpcSolveResult r;
  // A violation within 1e-9·(1 + |bound|) is rounding: projected silently, status kept.
  s.script = [](MpcNlp&, const MpcSolverBudget&, MpcSolveResult* r) { Succeed(r, Vec({1 + 1.5e-9, 0, -1 - 1e-9})); };
  s.Solve(*nlp, Eigen::VectorXd::Zero(3), MpcSolverBudget{}, &r);
  EXPECT_EQ(r.status, MpcSolveStatus::kSolved) << r.message;
  EXPECT_EQ(r.z, Vec({1, 0, -1}));
  // A real violation is a numerical failure, and z falls back to the projected start.
  s.script = [](MpcNlp&, const MpcSolverBudget&, MpcSolveResult* r) { Succeed(r, Vec({1.01, 0, 0})); };
  s.Solve(*nlp, Vec({0.5, 2, 0}), MpcSolverBudget{}, &r);
  EXPECT_EQ(r.status, MpcSolveStatus::kNumericalFailure);
  EXPECT_NE(r.message.find("violates upper bound 0: 1.01 > 1"), std::string::npos) << r.message;
  EXPECT_NE(r.message.find("(solver: scripted)"), std::string::npos) << r.message;
  EXPECT_EQ(r.z, Vec({0.5, 1, 0}));
  // Non-finite, wrong size.
  s.script = [](MpcNlp&, const MpcSolverBudget&, MpcSolveResult* r) { Succeed(r, Vec({0, kNaN, 0})); };
  s.Solve(*nlp, Eigen::VectorXd::Zero(3), MpcSolverBudget{}, &r);
  EXPECT_EQ(r.status, MpcSolveStatus::kNumericalFailure);
  EXPECT_NE(r.message.find("not finite (entry 1 = nan)"), std::string::npos) << r.message;
  EXPECT_TRUE(r.z.allFinite());
  s.script = [](MpcNlp&, const MpcSolverBudget&, MpcSolveResult* r) { Succeed(r, Eigen::VectorXd::Zero(2)); };
  s.Solve(*nlp, Eigen::VectorXd::Zero(3), MpcSolverBudget{}, &r);
  EXPECT_EQ(r.status, MpcSolveStatus::kNumericalFailure);
  EXPECT_NE(r.message.find("2 entries, expected 3"), std::string::npos) << r.message;
  EXPECT_EQ(r.z.size(), 3);
}

TEST(MpcSolverSeam, ExceptionsBecomeFailedStatus) {
  auto nlp = ConvexInterior();
  ScriptedSolver s;
  MpcSolveResult r;
  s.script = [](MpcNlp&, const MpcSolverBudget&, MpcSolveResult*) { throw std::runtime_error("back end exploded"); };
  ASSERT_NO_THROW(s.Solve(*nlp, Eigen::VectorXd::Zero(3), MpcSolverBudget{}, &r));
  EXPECT_EQ(r.status, MpcSolveStatus::kFailed);
  EXPECT_EQ(r.message, "the solver threw: back end exploded");
  EXPECT_EQ(r.z, Eigen::VectorXd::Zero(3));
  s.script = [](MpcNlp&, const MpcSolverBudget&, MpcSolveResult*) { throw 42; };
  ASSERT_NO_THROW(s.Solve(*nlp, Eigen::VectorXd::Zero(3), MpcSolverBudget{}, &r));
  EXPECT_EQ(r.status, MpcSolveStatus::kFailed);
}

TEST(MpcSolverSeam, DoesNotAllocateAfterTheFirstSolve) {
  // The seam itself (validation, projection, counting, timing, checks, objective) and the
  // Gauss–Newton Hessian reuse their storage: a second solve of the same size allocates nothing.
  // (The NLP is the linear MPC (d), whose own evaluations do not allocate.)
  auto nlp = LinearMpcSaturated();
  ScriptedSolver s;
  s.script = [](MpcNlp& nlp, const MpcSolverBudget&, MpcSolveResult* r) {
    double H[100];
    nlp.GaussNewtonHessian(r->z.data(), H);
    r->z[0] = 1;
    r->status = MpcSolveStatus::kSolved;
    r->message = "ok";
  };
  const Eigen::VectorXd z0 = Eigen::VectorXd::Constant(LinearMpc::kN, 3);
  MpcSolveResult r;
  s.Solve(*nlp, z0, MpcSolverBudget{}, &r);
  const MpcSolverBudget budget;
  const long allocations = CountAllocations([&] { s.Solve(*nlp, z0, budget, &r); });
  if (allocations < 0) GTEST_SKIP() << "no allocation counter in this build";
  EXPECT_EQ(allocations, 0);
  // The counter sees allocations at all (a resized result vector is one).
  MpcSolveResult fresh;
  EXPECT_GE(CountAllocations([&] { s.Solve(*nlp, z0, budget, &fresh); }), 1);
  EXPECT_EQ(r.status, MpcSolveStatus::kSolved) << r.message;
}

TEST(MpcSolverSeam, StatusNames) {
  EXPECT_STREQ(ToString(MpcSolveStatus::kSolved), "solved");
  EXPECT_STREQ(ToString(MpcSolveStatus::kAcceptable), "acceptable");
  EXPECT_STREQ(ToString(MpcSolveStatus::kIterationLimit), "iteration_limit");
  EXPECT_STREQ(ToString(MpcSolveStatus::kTimeLimit), "time_limit");
  EXPECT_STREQ(ToString(MpcSolveStatus::kNumericalFailure), "numerical_failure");
  EXPECT_STREQ(ToString(MpcSolveStatus::kInvalidInput), "invalid_input");
  EXPECT_STREQ(ToString(MpcSolveStatus::kFailed), "failed");
  EXPECT_EQ(MpcSolverBudget{}.Validate(), "");
}

TEST(MpcNlpGaussNewton, IsTwoJtJ) {
  // Rosenbrock at z = (0.3, −0.7): J = [−20z₁ 10; −1 0] = [−6 10; −1 0], so
  // 2JᵀJ = 2 [36 + 1, −60; −60, 100] = [74 −120; −120 200].
  auto nlp = RosenbrockInterior();
  const double z[2] = {0.3, -0.7};
  double H[4];
  nlp->GaussNewtonHessian(z, H);
  EXPECT_NEAR(H[0], 74, 1e-12);
  EXPECT_NEAR(H[1], -120, 1e-12);
  EXPECT_NEAR(H[2], -120, 1e-12);
  EXPECT_NEAR(H[3], 200, 1e-12);
  // At a zero-residual point (1, 1) Gauss–Newton equals the exact Hessian.
  const double z1[2] = {1, 1};
  double Hx[4];
  nlp->GaussNewtonHessian(z1, H);
  nlp->Hessian(z1, Hx);
  for (int k = 0; k < 4; ++k) EXPECT_NEAR(H[k], Hx[k], 1e-12);
  // A larger problem after a smaller one (the work buffer grows).
  auto mpc = LinearMpcInterior();
  Eigen::VectorXd u = Eigen::VectorXd::Constant(LinearMpc::kN, 0.1);
  RowMajor H10(LinearMpc::kN, LinearMpc::kN), J(2 * LinearMpc::kN, LinearMpc::kN);
  Eigen::VectorXd res(2 * LinearMpc::kN);
  mpc->GaussNewtonHessian(u.data(), H10.data());
  mpc->Residuals(u.data(), res.data(), J.data());
  EXPECT_LE((H10 - 2.0 * J.transpose() * J).lpNorm<Eigen::Infinity>(), 1e-12);
}

}  // namespace
}  // namespace issmpc
