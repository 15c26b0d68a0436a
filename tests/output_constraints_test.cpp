// Output constraints of the MPC (docs/paper-notes.md#output-constraints): the constraint rows and
// their Jacobian (against central differences), the solvers that take them (the bound of an
// unconstrained optimum that violates it becomes active), the refusal by bound-only solvers, and the
// band metrics.
#include <algorithm>
#include <cmath>
#include <map>
#include <string>

#include <gtest/gtest.h>

#include "issmpc/closed_loop.h"
#include "issmpc/lstm_io.h"
#include "issmpc/lstm_control.h"
#include "issmpc/mpc.h"
#include "test_util.h"
#include "trace_util.h"

namespace issmpc {
namespace {

std::string FixtureModel() { return test::SourceDir() + "/tests/fixtures/ph_lstm_nx7.json"; }

/// The paper's MPC on the fixture model with the target at ȳ = 0.4 (normalised) from the steady
/// state of ū = −0.3, with an upper output bound y ≤ y_max (NaN: none).
struct Constrained {
  std::unique_ptr<RecurrentModel> model;
  std::unique_ptr<MpcProblem> problem;
  explicit Constrained(double y_max = 0.1) {
    const LstmModelFile mf = LoadModelFile(FixtureModel());
    model = test::AsModel(mf.model);
    MpcSettings s;
    if (!std::isnan(y_max)) s.y_max = Eigen::VectorXd::Constant(1, y_max);
    const TerminalWeight w =
        ComputeModelTerminalWeight(*model, Eigen::MatrixXd::Identity(model->state_dim(), model->state_dim()), nullptr);
    problem = std::make_unique<MpcProblem>(*model, s, w);
    const Eigen::VectorXd lo = Eigen::VectorXd::Constant(1, -1.0), hi = Eigen::VectorXd::Constant(1, 1.0);
    problem->SetTarget(ComputeEquilibrium(*model, Eigen::VectorXd::Constant(1, 0.4), lo, hi));
    problem->SetInitialState(SteadyState(*model, Eigen::VectorXd::Constant(1, -0.3)));
  }
};

TEST(OutputConstraints, RowsAndJacobianMatchTheDefinition) {
  Constrained c;
  MpcProblem& p = *c.problem;
  const int N = p.horizon_steps(), nz = p.num_variables();
  ASSERT_EQ(p.num_constraints(), N);  // one upper bound per stage i = 1..N
  Eigen::VectorXd z = Eigen::VectorXd::LinSpaced(nz, -0.2, 0.6);
  const Eigen::VectorXd d_hat = Eigen::VectorXd::Constant(1, 0.03);
  p.SetOutputOffset(d_hat);
  Eigen::VectorXd g(N);
  Eigen::MatrixXd J(N, nz);
  Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> Jr(N, nz);
  p.Constraints(z.data(), g.data(), Jr.data());
  // The definition: c_i = y(k+i) + d̂ − y_max with y = g(χ) along the predicted trajectory.
  Eigen::MatrixXd chi;
  p.Predict(z.data(), &chi);
  for (int i = 1; i <= N; ++i) {
    Eigen::VectorXd y(1);
    c.model->Output(chi.col(i), y);
    EXPECT_NEAR(g[i - 1], y[0] + 0.03 - 0.1, 1e-14) << "stage " << i;
  }
  // The values alone (no Jacobian) are the same.
  Eigen::VectorXd g2(N);
  p.Constraints(z.data(), g2.data(), nullptr);
  EXPECT_EQ(g, g2);
  // Central differences, h = 1e-6: agreement to 1e-7 (the rows are smooth in U).
  for (int j = 0; j < nz; ++j) {
    Eigen::VectorXd zp = z, zm = z, gp(N), gm(N);
    zp[j] += 1e-6;
    zm[j] -= 1e-6;
    p.Constraints(zp.data(), gp.data(), nullptr);
    p.Constraints(zm.data(), gm.data(), nullptr);
    const Eigen::VectorXd fd = (gp - gm) / 2e-6;
    EXPECT_LT((fd - Jr.col(j)).lpNorm<Eigen::Infinity>(), 1e-7) << "column " << j;
  }
  // χ(k+i) does not depend on later moves: the Jacobian is lower block-triangular.
  for (int i = 0; i < N; ++i)
    for (int j = i + 1; j < nz; ++j) EXPECT_EQ(Jr(i, j), 0.0);
}

TEST(OutputConstraints, SettingsAreChecked) {
  const LstmModelFile mf = LoadModelFile(FixtureModel());
  MpcSettings s;
  s.y_min = Eigen::VectorXd::Constant(1, 0.5);
  s.y_max = Eigen::VectorXd::Constant(1, 0.2);
  EXPECT_NE(CompleteForLstm(s, mf.model).find("must be < mpc.output_max"), std::string::npos)
      << CompleteForLstm(s, mf.model);
  s.y_min = Eigen::VectorXd::Constant(2, 0.0);
  EXPECT_NE(CompleteForLstm(s, mf.model).find("n_y = 1"), std::string::npos);
  s.y_min = Eigen::VectorXd::Constant(1, NAN);
  s.y_max.resize(0);
  EXPECT_NE(CompleteForLstm(s, mf.model).find("NaN"), std::string::npos);
}

/// The highest predicted output of plan z.
double PeakOutput(MpcProblem& p, const RecurrentModel& model, const Eigen::VectorXd& z) {
  Eigen::MatrixXd chi;
  p.Predict(z.data(), &chi);
  double peak = -1e300;
  for (int i = 1; i < chi.cols(); ++i) {
    Eigen::VectorXd y(1);
    model.Output(chi.col(i), y);
    peak = std::max(peak, y[0]);
  }
  return peak;
}

// A bound 0.02 below the unconstrained optimum's highest predicted output: the unconstrained plan is
// infeasible, so a solver that takes constraints must return a feasible plan on which the bound is
// active (were it inactive, that plan would be a local optimum of the unconstrained problem too).
TEST(OutputConstraints, SolversWithGeneralConstraintsKeepTheBoundActive) {
  PluginRegistry& reg = test::BuildRegistry();
  int solved = 0;
  for (const char* name : {"ipopt", "nlopt"}) {
    if (!reg.Has(PluginCategory::kMpcSolver, name)) continue;
    auto solver = reg.CreateWithDefaults<MpcSolver>(name);
    MpcSolverBudget budget;
    budget.max_iterations = 500;
    MpcSolveResult r;
    Constrained free_problem(NAN);
    const Eigen::VectorXd z0 = Eigen::VectorXd::Constant(free_problem.problem->num_variables(), -0.3);
    solver->Solve(*free_problem.problem, z0, budget, &r);
    ASSERT_TRUE(r.usable()) << name << ": " << r.message;
    const double peak = PeakOutput(*free_problem.problem, *free_problem.model, r.z);
    Constrained c(peak - 0.02);
    ASSERT_EQ(solver->CheckConstraintSupport(c.problem->num_constraints()), "") << name;
    solver->Solve(*c.problem, z0, budget, &r);
    ASSERT_TRUE(r.usable()) << name << ": " << r.message;
    Eigen::VectorXd g(c.problem->num_constraints());
    c.problem->Constraints(r.z.data(), g.data(), nullptr);
    EXPECT_LE(g.maxCoeff(), 1e-6) << name;   // feasible
    EXPECT_GT(g.maxCoeff(), -1e-4) << name;  // and the bound is active
    ++solved;
  }
  if (solved == 0) GTEST_SKIP() << "needs mpc_solver/ipopt or mpc_solver/nlopt";
}

TEST(OutputConstraints, BoundOnlySolversRefuseWithTheReason) {
  PluginRegistry& reg = test::BuildRegistry();
  int checked = 0;
  for (const char* name : {"projected_newton", "ceres"}) {
    if (!reg.Has(PluginCategory::kMpcSolver, name)) continue;
    Constrained c;
    auto solver = reg.CreateWithDefaults<MpcSolver>(name);
    EXPECT_NE(solver->CheckConstraintSupport(3).find("input bounds only"), std::string::npos) << name;
    MpcSolveResult r;
    solver->Solve(*c.problem, Eigen::VectorXd::Zero(c.problem->num_variables()), MpcSolverBudget{}, &r);
    EXPECT_EQ(r.status, MpcSolveStatus::kInvalidInput) << name;
    EXPECT_NE(r.message.find("general constraints"), std::string::npos) << r.message;
    ++checked;
  }
  if (checked == 0) GTEST_SKIP() << "needs mpc_solver/projected_newton or mpc_solver/ceres";
  if (reg.Has(PluginCategory::kMpcSolver, "nlopt")) {
    std::map<std::string, RawValue> raw;
    RawValue v;
    v.text = "LD_LBFGS";
    raw["algorithm"] = v;
    auto lbfgs = reg.Create<MpcSolver>(
        "nlopt", ParseOptions(reg.Descriptor(PluginCategory::kMpcSolver, "nlopt").options, raw, "mpc_solvers.nlopt"));
    EXPECT_NE(lbfgs->CheckConstraintSupport(1).find("LD_SLSQP"), std::string::npos);
  }
}

TEST(ClosedLoopMetrics, OutputBandViolationsAreCountedOnThePlantOutput) {
  ClosedLoopSettings s;
  s.sample_time_s = 10;
  s.start_time_s = 20;
  s.setpoints = Eigen::MatrixXd::Constant(1, 1, 8.0);
  s.hold_times_s = Eigen::VectorXd::Constant(1, 100.0);
  s.initial_input = Eigen::VectorXd::Constant(1, 15.0);
  s.output_max = Eigen::VectorXd::Constant(1, 7.8);
  const int T = s.num_samples();
  ClosedLoopTrace tr = test::ConstantTrace(T, 10.0, 15.0, 7.7, 2, 8.0);
  tr.y(0, 0) = 9.0;   // before the controller: not counted
  tr.y(5, 0) = 7.85;  // two violations, the worst 0.1 pH
  tr.y(6, 0) = 7.9;
  const ClosedLoopMetrics m =
      ComputeClosedLoopMetrics(tr, s, Eigen::VectorXd::Constant(1, 12.5), Eigen::VectorXd::Constant(1, 17.0));
  EXPECT_EQ(m.output_band_violations, 2);
  EXPECT_NEAR(m.output_band_max_excursion, 0.1, 1e-12);
}

}  // namespace
}  // namespace issmpc
