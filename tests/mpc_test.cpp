// The MPC core (mpc.h; paper, Section "Model Predictive Control design"; docs/paper-notes.md#mpc-prediction-indices to
// docs/paper-notes.md#mpc-paper-test): settings, equilibria, the terminal weight, the single-shooting problem's exact
// derivatives (against finite differences), the allocation-free evaluation paths, and the receding-horizon controller's
// warm start and fallback (with fake solvers defined here).
#include "issmpc/lstm_control.h"
#include "issmpc/mpc.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <Eigen/Eigenvalues>
#include <atomic>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <limits>
#include <stdexcept>
#include <string>
#include <vector>

#include "issmpc/certificate.h"
#include "issmpc/error.h"
#include "issmpc/lstm.h"
#include "issmpc/lstm_io.h"
#include "issmpc/model_lstm.h"
#include "issmpc/rng.h"
#include "support/malloc_counter.h"
#include "support/ph_lstm_fixture.h"
#include "test_util.h"

namespace issmpc {
namespace {

using ::testing::HasSubstr;

using test::AllocationScope;

const LstmModelFile& Fixture() { return test::PhLstmFixture(); }
using test::NormalizedPh;

/// A random δISS network: random weights, shrunk until Prop 2 holds (as TrainingProblem::InitialModel).
LstmModel RandomDeltaIss(int nx, int nu, int ny, std::uint64_t seed) {
  LstmModel m = LstmModel::Random(nx, nu, ny, seed, 0.8);
  for (int k = 0; k < 80 && !Certify(m).delta_iss; ++k) {
    m.W *= 0.85;
    m.U *= 0.85;
    m.b *= 0.85;
  }
  EXPECT_TRUE(Certify(m).delta_iss);
  m.b_y.setConstant(0.1);
  return m;
}

Eigen::VectorXd Vec1(double v) { return Eigen::VectorXd::Constant(1, v); }

double LambdaMax(const Eigen::MatrixXd& s) {
  return Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd>(s, Eigen::EigenvaluesOnly).eigenvalues().maxCoeff();
}

TerminalWeight WeightFor(const LstmModel& m, const MpcSettings& s) {
  MpcSettings c = s;
  EXPECT_EQ(CompleteForLstm(c, m), "");
  return ComputeTerminalWeight(Certify(m).A_delta, LambdaMax(c.Q)).OnState(m.nx());
}

/// A problem on `model` with target the equilibrium of ȳ = y_bar, a state reached by a random
/// input from zero, and a random point z in the bounds (all from `seed`).
struct ProblemCase {
  std::unique_ptr<MpcProblem> problem;
  ModelEquilibrium eq;
  Eigen::VectorXd z;
};
ProblemCase MakeCase(const LstmModel& model, MpcSettings s, std::uint64_t seed) {
  ProblemCase c;
  Rng rng(seed, 7);
  CompleteForLstm(s, model);
  // The set-point: the steady-state output of a random input in the bounds.
  Eigen::VectorXd u_star(model.nu());
  for (int a = 0; a < model.nu(); ++a) u_star[a] = rng.Uniform(0.8 * s.u_min[a], 0.8 * s.u_max[a]);
  const Eigen::VectorXd chi_star = LstmSteadyState(model, u_star);
  Eigen::VectorXd y_star(model.ny());
  model.Output(chi_star.tail(model.nx()), y_star);
  c.eq = ComputeEquilibrium(model, y_star, s.u_min, s.u_max);
  c.problem = std::make_unique<MpcProblem>(*test::AsModel(model), s, WeightFor(model, s));
  c.problem->SetTarget(c.eq);
  Eigen::VectorXd chi = Eigen::VectorXd::Zero(model.state_dim()), u(model.nu());
  for (int k = 0; k < 30; ++k) {
    for (int a = 0; a < model.nu(); ++a) u[a] = rng.Uniform(-1, 1);
    model.StepState(chi, u, chi);
  }
  c.problem->SetInitialState(chi);
  c.z.resize(c.problem->num_variables());
  for (int i = 0; i < c.z.size(); ++i) c.z[i] = rng.Uniform(c.problem->lower()[i], c.problem->upper()[i]);
  return c;
}

// ---- derivative checks --------------------------------------------------------------------------------

struct DerivativeErrors {
  double cost_vs_residuals = 0, cost_vs_paper = 0, gradient = 0, jacobian = 0, hessian = 0, hessian_symmetry = 0,
         gauss_newton = 0;
};

/// Every derivative of the problem against central finite differences (relative to the entry scale).
DerivativeErrors CheckDerivatives(MpcProblem& p, const ModelEquilibrium& eq, Eigen::VectorXd z) {
  DerivativeErrors e;
  const int nz = p.num_variables(), nr = p.num_residuals();
  const LstmModel m = LstmModelOf(p.model());
  const int n = m.nx();
  Eigen::VectorXd g(nz), r(nr), gp(nz), gm(nz), rp(nr), rm(nr);
  Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> J(nr, nz), H(nz, nz), GN(nz, nz);
  const double f = p.Cost(z.data(), g.data());
  p.Residuals(z.data(), r.data(), J.data());
  p.Hessian(z.data(), H.data());
  p.GaussNewtonHessian(z.data(), GN.data());
  e.cost_vs_residuals = std::abs(f - (r.squaredNorm() + p.constant_cost())) / (1 + std::abs(f));
  // Eq. (mpc:costfunction) written out from the predicted trajectory, with Δ = [‖x − x̄‖, ‖ξ − ξ̄‖]ᵀ.
  {
    Eigen::MatrixXd chi;
    p.Predict(z.data(), &chi);
    const MpcSettings& s = p.settings();
    const int N = p.horizon_steps(), nu = m.nu();
    double J_paper = 0;
    for (int i = 0; i < N; ++i) {
      const Eigen::VectorXd ex = chi.col(i) - eq.chi, eu = z.segment(i * nu, nu) - eq.u;
      J_paper += ex.dot(s.Q * ex) + eu.dot(s.R * eu);
    }
    const Eigen::Vector2d delta((chi.col(N).head(n) - eq.chi.head(n)).norm(),
                                (chi.col(N).tail(n) - eq.chi.tail(n)).norm());
    const DeltaTerminalWeight w = ComputeTerminalWeight(Certify(m).A_delta, LambdaMax(s.Q));
    J_paper += delta.dot(w.P * delta);
    e.cost_vs_paper = std::abs(f - J_paper) / (1 + std::abs(f));
  }
  const double h = 1e-5;
  Eigen::VectorXd zp = z, zm = z;
  for (int j = 0; j < nz; ++j) {
    zp[j] = z[j] + h;
    zm[j] = z[j] - h;
    const double fd = (p.Cost(zp.data(), gp.data()) - p.Cost(zm.data(), gm.data())) / (2 * h);
    e.gradient = std::max(e.gradient, std::abs(fd - g[j]) / (1 + std::abs(g[j])));
    const Eigen::VectorXd hcol = (gp - gm) / (2 * h);
    for (int i = 0; i < nz; ++i) e.hessian = std::max(e.hessian, std::abs(hcol[i] - H(i, j)) / (1 + std::abs(H(i, j))));
    p.Residuals(zp.data(), rp.data(), nullptr);
    p.Residuals(zm.data(), rm.data(), nullptr);
    const Eigen::VectorXd jcol = (rp - rm) / (2 * h);
    for (int i = 0; i < nr; ++i)
      e.jacobian = std::max(e.jacobian, std::abs(jcol[i] - J(i, j)) / (1 + std::abs(J(i, j))));
    zp[j] = zm[j] = z[j];
  }
  e.hessian_symmetry = (H - H.transpose()).cwiseAbs().maxCoeff();
  const Eigen::MatrixXd gn = 2.0 * J.transpose() * J;
  e.gauss_newton = (GN - gn).cwiseAbs().maxCoeff() / (1 + gn.cwiseAbs().maxCoeff());
  // The gradient is also 2Jᵀr (f = ‖r‖² + c).
  e.gradient =
      std::max(e.gradient, (g - 2.0 * J.transpose() * r).cwiseAbs().maxCoeff() / (1 + g.cwiseAbs().maxCoeff()));
  return e;
}

void ExpectDerivatives(const DerivativeErrors& e, const std::string& label) {
  std::printf(
      "[%s] |f − ‖r‖² − c| %.2e, |f − J_paper| %.2e, gradient %.2e, Jacobian %.2e, Hessian %.2e, "
      "asymmetry %.1e, GN vs 2JᵀJ %.1e\n",
      label.c_str(), e.cost_vs_residuals, e.cost_vs_paper, e.gradient, e.jacobian, e.hessian, e.hessian_symmetry,
      e.gauss_newton);
  EXPECT_LT(e.cost_vs_residuals, 1e-13) << label;
  EXPECT_LT(e.cost_vs_paper, 1e-12) << label;
  EXPECT_LT(e.gradient, 1e-7) << label;
  EXPECT_LT(e.jacobian, 1e-7) << label;
  EXPECT_LT(e.hessian, 1e-6) << label;
  EXPECT_EQ(e.hessian_symmetry, 0.0) << label;
  EXPECT_LT(e.gauss_newton, 1e-14) << label;
}

TEST(MpcProblem, ExactDerivativesOnTheFixtureModel) {
  const LstmModel& m = Fixture().model;
  MpcSettings s;  // the paper's tuning: N = 10, Q = I, R = 5
  ProblemCase c = MakeCase(m, s, 1);
  EXPECT_EQ(c.problem->num_variables(), 10);
  EXPECT_EQ(c.problem->num_residuals(), 10 * (1 + 14));
  ExpectDerivatives(CheckDerivatives(*c.problem, c.eq, c.z), "fixture N=10");
  // Points on the bounds (the solver's usual place) and the warm start ū·1.
  Eigen::VectorXd z = c.z;
  for (int i = 0; i < z.size(); ++i) z[i] = i % 2 ? 1.0 : -1.0;
  ExpectDerivatives(CheckDerivatives(*c.problem, c.eq, z), "fixture bang-bang");
}

TEST(MpcProblem, ExactDerivativesOnRandomNetworksWithGeneralWeights) {
  for (std::uint64_t seed = 1; seed <= 3; ++seed) {
    const int nu = seed == 3 ? 2 : 1;
    const LstmModel m = RandomDeltaIss(3 + static_cast<int>(seed), nu, nu, seed);
    MpcSettings s;
    s.horizon_steps = 3 + 2 * static_cast<int>(seed);
    // Full (non-diagonal) SPD weights exercise the Cholesky factors in the residuals.
    Rng rng(seed, 3);
    Eigen::MatrixXd G(m.state_dim(), m.state_dim()), Gr(nu, nu);
    for (int i = 0; i < G.size(); ++i) G.data()[i] = rng.Uniform(-1, 1);
    for (int i = 0; i < Gr.size(); ++i) Gr.data()[i] = rng.Uniform(-1, 1);
    s.Q = G * G.transpose() + 0.5 * Eigen::MatrixXd::Identity(m.state_dim(), m.state_dim());
    s.R = Gr * Gr.transpose() + 0.3 * Eigen::MatrixXd::Identity(nu, nu);
    s.u_min = Eigen::VectorXd::Constant(nu, -0.7);
    s.u_max = Eigen::VectorXd::Constant(nu, 0.9);
    ProblemCase c = MakeCase(m, s, 10 + seed);
    ExpectDerivatives(CheckDerivatives(*c.problem, c.eq, c.z), "random seed " + std::to_string(seed));
  }
}

TEST(MpcProblem, HorizonOfOneStep) {
  const LstmModel m = RandomDeltaIss(4, 1, 1, 21);
  MpcSettings s;
  s.horizon_steps = 1;
  ProblemCase c = MakeCase(m, s, 22);
  EXPECT_EQ(c.problem->num_residuals(), 1 + 8);
  ExpectDerivatives(CheckDerivatives(*c.problem, c.eq, c.z), "N=1");
}

TEST(MpcProblem, TheEquilibriumIsAStationaryPointWithZeroCost) {
  // At χ(k) = χ̄ the input ū keeps every prediction at χ̄ (χ̄ = f(χ̄, ū)), so every term of
  // eq. (mpc:costfunction) vanishes there and J ≥ 0 is at its minimum: J = 0 and ∇J = 0.
  const LstmModel& m = Fixture().model;
  MpcSettings s;
  CompleteForLstm(s, m);
  const ModelEquilibrium eq = ComputeEquilibrium(m, Vec1(NormalizedPh(7.0)), s.u_min, s.u_max);
  MpcProblem p(*test::AsModel(m), s, WeightFor(m, s));
  p.SetTarget(eq);
  p.SetInitialState(eq.chi);
  const Eigen::VectorXd z = Eigen::VectorXd::Constant(p.num_variables(), eq.u[0]);
  Eigen::VectorXd g(p.num_variables()), r(p.num_residuals());
  const double f = p.Cost(z.data(), g.data());
  p.Residuals(z.data(), r.data(), nullptr);
  std::printf("at the equilibrium: J = %.2e, |∇J|∞ = %.2e, |r|∞ = %.2e, constant = %.2e\n", f,
              g.lpNorm<Eigen::Infinity>(), r.lpNorm<Eigen::Infinity>(), p.constant_cost());
  EXPECT_LT(f, 1e-20);
  EXPECT_LT(g.lpNorm<Eigen::Infinity>(), 1e-10);
  EXPECT_LT(r.lpNorm<Eigen::Infinity>(), 1e-11);
  // The Hessian there is the Gauss–Newton one (r = 0) and positive definite (R ≻ 0).
  Eigen::MatrixXd H(p.num_variables(), p.num_variables()), GN(p.num_variables(), p.num_variables());
  p.Hessian(z.data(), H.data());
  p.GaussNewtonHessian(z.data(), GN.data());
  EXPECT_LT((H - GN).cwiseAbs().maxCoeff(), 1e-9);
  EXPECT_GT(Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd>(H).eigenvalues().minCoeff(), 2 * 5.0 - 1e-9);  // ≥ 2R
}

TEST(MpcProblem, SizesBoundsAndPredictions) {
  const LstmModel m = RandomDeltaIss(3, 2, 2, 5);
  MpcSettings s;
  s.horizon_steps = 4;
  s.u_min = Eigen::Vector2d(-0.5, -1.0);
  s.u_max = Eigen::Vector2d(0.25, 1.0);
  ProblemCase c = MakeCase(m, s, 6);
  MpcProblem& p = *c.problem;
  ASSERT_EQ(p.num_variables(), 8);
  EXPECT_EQ(p.num_residuals(), 4 * (2 + 6));
  for (int i = 0; i < 4; ++i) {
    EXPECT_EQ(p.lower()[2 * i], -0.5);
    EXPECT_EQ(p.lower()[2 * i + 1], -1.0);
    EXPECT_EQ(p.upper()[2 * i], 0.25);
    EXPECT_EQ(p.upper()[2 * i + 1], 1.0);
  }
  Eigen::MatrixXd chi;
  p.Predict(c.z.data(), &chi);
  ASSERT_EQ(chi.rows(), 6);
  ASSERT_EQ(chi.cols(), 5);
  EXPECT_EQ((chi.col(0) - p.initial_state()).norm(), 0.0);
  Eigen::VectorXd next(6);
  for (int i = 0; i < 4; ++i) {  // docs/paper-notes.md#mpc-prediction-indices: χ(k+i+1) = f(χ(k+i), u(k+i)) from χ(k)
    m.StepState(chi.col(i), c.z.segment(2 * i, 2), next);
    EXPECT_LT((next - chi.col(i + 1)).norm(), 1e-15);
  }
  // The constant is the i = 0 state term ‖χ(k) − χ̄‖²_Q.
  const Eigen::VectorXd e0 = p.initial_state() - c.eq.chi;
  EXPECT_NEAR(p.constant_cost(), e0.squaredNorm(), 1e-14);
}

TEST(MpcProblem, EvaluationsDoNotAllocate) {
#ifndef ISSMPC_MALLOC_COUNTER
  GTEST_SKIP() << "malloc counter not available in this build (sanitizer or non-glibc)";
#else
  const LstmModel& m = Fixture().model;
  ProblemCase c = MakeCase(m, MpcSettings{}, 3);
  MpcProblem& p = *c.problem;
  std::vector<double> g(p.num_variables()), r(p.num_residuals()),
      J(static_cast<std::size_t>(p.num_residuals()) * p.num_variables()),
      H(static_cast<std::size_t>(p.num_variables()) * p.num_variables());
  AllocationScope probe;  // the counter itself works
  std::vector<double>* v = new std::vector<double>(100);
  delete v;
  ASSERT_GT(probe.Stop(), 0);
  AllocationScope scope;
  double f = 0;
  for (int k = 0; k < 3; ++k) {
    f += p.Cost(c.z.data(), nullptr);
    f += p.Cost(c.z.data(), g.data());
    p.Residuals(c.z.data(), r.data(), nullptr);
    p.Residuals(c.z.data(), r.data(), J.data());
    p.Hessian(c.z.data(), H.data());
    p.SetInitialState(c.eq.chi);
    p.SetTarget(c.eq);
  }
  const long allocations = scope.Stop();
  EXPECT_TRUE(std::isfinite(f));
  EXPECT_EQ(allocations, 0) << "Cost / Residuals / Hessian / SetTarget / SetInitialState allocated";
#endif
}

// ---- settings -----------------------------------------------------------------------------------------

TEST(MpcSettings, DefaultsAreThePapersTuning) {
  const LstmModel& m = Fixture().model;
  MpcSettings s;
  EXPECT_EQ(CompleteForLstm(s, m), "");
  EXPECT_EQ(s.horizon_steps, 10);                                // docs/paper-notes.md#mpc-paper-test: N = 10
  EXPECT_TRUE(s.Q.isApprox(Eigen::MatrixXd::Identity(14, 14)));  // Q = I_{2 n_x}
  EXPECT_EQ(s.R.rows(), 1);                                      // R = 5
  EXPECT_EQ(s.R(0, 0), 5.0);
  EXPECT_EQ(s.u_min[0], -1.0);  // eq. (model:bound_u), normalised
  EXPECT_EQ(s.u_max[0], 1.0);
}

TEST(MpcSettings, BadSettingsAreRejectedWithWhatIsAllowed) {
  const LstmModel& m = Fixture().model;
  auto error = [&](auto mutate) {
    MpcSettings s;
    mutate(s);
    return CompleteForLstm(s, m);
  };
  EXPECT_THAT(error([](MpcSettings& s) { s.horizon_steps = 0; }), HasSubstr("horizon_steps must be an integer >= 1"));
  EXPECT_THAT(error([](MpcSettings& s) { s.Q = Eigen::MatrixXd::Identity(3, 3); }),
              HasSubstr("mpc.Q must be a symmetric positive definite 14 × 14 matrix"));
  EXPECT_THAT(error([](MpcSettings& s) { s.Q = Eigen::MatrixXd::Identity(3, 3); }), HasSubstr("got 3 × 3"));
  EXPECT_THAT(error([](MpcSettings& s) {
                s.Q = Eigen::MatrixXd::Identity(14, 14);
                s.Q(0, 1) = 0.5;
              }),
              HasSubstr("not symmetric"));
  EXPECT_THAT(error([](MpcSettings& s) {
                s.Q = Eigen::MatrixXd::Identity(14, 14);
                s.Q(3, 3) = -1;
              }),
              HasSubstr("smallest eigenvalue is -1"));
  EXPECT_THAT(error([](MpcSettings& s) {
                s.Q = Eigen::MatrixXd::Identity(14, 14);
                s.Q(3, 3) = 0;  // only semidefinite
              }),
              HasSubstr("smallest eigenvalue is 0"));
  EXPECT_THAT(error([](MpcSettings& s) {
                s.Q = Eigen::MatrixXd::Identity(14, 14);
                s.Q(2, 2) = NAN;
              }),
              HasSubstr("non-finite"));
  EXPECT_THAT(error([](MpcSettings& s) { s.R = Eigen::MatrixXd::Zero(1, 1); }),
              HasSubstr("mpc.R must be a symmetric positive definite 1 × 1 matrix"));
  EXPECT_THAT(error([](MpcSettings& s) { s.R = Eigen::MatrixXd::Identity(2, 2); }), HasSubstr("got 2 × 2"));
  EXPECT_THAT(error([](MpcSettings& s) {
                s.u_min = Vec1(0.5);
                s.u_max = Vec1(0.5);
              }),
              HasSubstr("mpc.u_min must be < mpc.u_max; got [0.5, 0.5]"));
  EXPECT_THAT(error([](MpcSettings& s) { s.u_max = Vec1(1.5); }), HasSubstr("must lie within [−1, 1]"));
  EXPECT_THAT(error([](MpcSettings& s) { s.u_min = Vec1(-INFINITY); }), HasSubstr("must be finite"));
  EXPECT_THAT(error([](MpcSettings& s) { s.u_min = Eigen::VectorXd::Zero(2); }),
              HasSubstr("must have n_u = 1 entries each; got 2 and 1"));
  EXPECT_THAT(
      [] {
        MpcSettings s;
        return CompleteForLstm(s, LstmModel());
      }(),
      HasSubstr("n_x = 0"));
  // The constructors turn them into InputError (they are the scenario's mpc.* keys); a bad terminal
  // weight or a wrong-sized state is API misuse: std::invalid_argument.
  MpcSettings bad;
  bad.horizon_steps = -3;
  const TerminalWeight w = ComputeTerminalWeight(Certify(m).A_delta, 1.0).OnState(m.nx());
  try {
    MpcProblem p(*test::AsModel(m), bad, w);
    FAIL() << "accepted N = -3";
  } catch (const InputError& e) {
    EXPECT_THAT(e.what(), HasSubstr("got -3"));
  }
  TerminalWeight asymmetric = w;
  asymmetric.P_chi(0, 1) = 0.1;  // P_χ must be symmetric positive definite
  EXPECT_THROW(MpcProblem(*test::AsModel(m), MpcSettings{}, asymmetric), std::invalid_argument);
  MpcProblem p(*test::AsModel(m), MpcSettings{}, w);
  EXPECT_THROW(p.SetInitialState(Eigen::VectorXd::Zero(13)), std::invalid_argument);
  EXPECT_THROW(p.SetInitialState(Eigen::VectorXd::Constant(14, NAN)), std::invalid_argument);
  ModelEquilibrium eq{Vec1(0), Eigen::VectorXd::Zero(7), Vec1(0)};
  EXPECT_THROW(p.SetTarget(eq), std::invalid_argument);
}

// ---- equilibria ---------------------------------------------------------------------------------------

TEST(Equilibrium, ThePapersSetPointsOnTheFixture) {
  // docs/paper-notes.md#mpc-paper-test: ȳ ∈ {7, 8, 6.5, 6, 7.5} pH, each (ū, χ̄) from the LSTM itself.
  const LstmModel& m = Fixture().model;
  MpcSettings s;
  CompleteForLstm(s, m);
  Eigen::VectorXd next(14), y(1);
  for (double ph : {7.0, 8.0, 6.5, 6.0, 7.5}) {
    const double yn = NormalizedPh(ph);
    const ModelEquilibrium eq = ComputeEquilibrium(m, Vec1(yn), s.u_min, s.u_max);
    m.StepState(eq.chi, eq.u, next);
    m.Output(eq.chi.tail(7), y);
    std::printf("pH %.1f: ȳ = %+.6f, ū = %+.6f (q3 = %.4f mL/s), |f(χ̄, ū) − χ̄|∞ = %.1e, |y − ȳ| = %.1e\n", ph, yn,
                eq.u[0], 12.5 + (eq.u[0] + 1) / 2 * 4.5, (next - eq.chi).lpNorm<Eigen::Infinity>(),
                std::abs(y[0] - yn));
    EXPECT_LT((next - eq.chi).lpNorm<Eigen::Infinity>(), 1e-10) << ph;
    EXPECT_LT(std::abs(y[0] - yn), 1e-10) << ph;
    EXPECT_NEAR(eq.y[0], yn, 1e-10) << ph;
    EXPECT_GE(eq.u[0], -1.0);
    EXPECT_LE(eq.u[0], 1.0);
  }
  // A more basic set-point needs more base (q3): the pH rises with the alkaline flow
  // (docs/paper-notes.md#ph-input-range).
  const double u7 = ComputeEquilibrium(m, Vec1(NormalizedPh(7.0)), s.u_min, s.u_max).u[0];
  const double u8 = ComputeEquilibrium(m, Vec1(NormalizedPh(8.0)), s.u_min, s.u_max).u[0];
  EXPECT_GT(u8, u7);
}

TEST(Equilibrium, UnreachableSetPointNamesTheReachableRange) {
  const LstmModel& m = Fixture().model;
  Eigen::VectorXd y(1);
  m.Output(LstmSteadyState(m, Vec1(-1.0)).tail(7), y);
  const double y_at_min = y[0];
  m.Output(LstmSteadyState(m, Vec1(1.0)).tail(7), y);
  const double y_at_max = y[0];
  for (double target : {std::max(y_at_min, y_at_max) + 0.05, std::min(y_at_min, y_at_max) - 0.05, 3.0}) {
    try {
      ComputeEquilibrium(m, Vec1(target), Vec1(-1), Vec1(1));
      FAIL() << "ȳ = " << target << " was accepted";
    } catch (const std::runtime_error& e) {
      const std::string msg = e.what();
      std::printf("%s\n", msg.c_str());
      EXPECT_THAT(msg, HasSubstr("cannot be reached"));
      const auto at = msg.find("spans [");
      ASSERT_NE(at, std::string::npos) << msg;
      double lo = 0, hi = 0;
      ASSERT_EQ(std::sscanf(msg.c_str() + at, "spans [%lf, %lf]", &lo, &hi), 2) << msg;
      // The fixture's steady-state output is monotone in ū, so the range is spanned by the bounds.
      EXPECT_NEAR(lo, std::min(y_at_min, y_at_max), 1e-5);
      EXPECT_NEAR(hi, std::max(y_at_min, y_at_max), 1e-5);
    }
  }
  // Tighter bounds shrink the reachable range: the output at ū = 1 is then out of reach.
  EXPECT_THROW(ComputeEquilibrium(m, Vec1(y_at_max), Vec1(-1), Vec1(0.5)), std::runtime_error);
  // Malformed requests.
  EXPECT_THROW(ComputeEquilibrium(m, Eigen::VectorXd::Zero(2), Vec1(-1), Vec1(1)), std::invalid_argument);
  EXPECT_THROW(ComputeEquilibrium(m, Vec1(NAN), Vec1(-1), Vec1(1)), std::invalid_argument);
  EXPECT_THROW(ComputeEquilibrium(m, Vec1(0), Vec1(1), Vec1(-1)), std::invalid_argument);
  EXPECT_THROW(LstmSteadyState(m, Eigen::VectorXd::Zero(2)), std::invalid_argument);
  const LstmModel non_square = RandomDeltaIss(3, 2, 1, 4);
  try {
    ComputeEquilibrium(non_square, Vec1(0), Eigen::VectorXd::Constant(2, -1), Eigen::VectorXd::Constant(2, 1));
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_THAT(e.what(), HasSubstr("n_u = n_y"));
  }
}

TEST(Equilibrium, SquareMultiInputCaseByNewton) {
  const LstmModel m = RandomDeltaIss(4, 2, 2, 8);
  const Eigen::Vector2d lo(-1, -1), hi(1, 1);
  Eigen::VectorXd next(8), y(2);
  for (const Eigen::Vector2d& u_star : {Eigen::Vector2d(0.3, -0.2), Eigen::Vector2d(-0.6, 0.5)}) {
    const Eigen::VectorXd chi_star = LstmSteadyState(m, u_star);
    Eigen::VectorXd y_star(2);
    m.Output(chi_star.tail(4), y_star);
    const ModelEquilibrium eq = ComputeEquilibrium(m, y_star, lo, hi);
    m.StepState(eq.chi, eq.u, next);
    m.Output(eq.chi.tail(4), y);
    EXPECT_LT((next - eq.chi).lpNorm<Eigen::Infinity>(), 1e-10);
    EXPECT_LT((y - y_star).lpNorm<Eigen::Infinity>(), 1e-10);
    EXPECT_TRUE((eq.u.array() >= lo.array()).all() && (eq.u.array() <= hi.array()).all());
  }
  try {
    ComputeEquilibrium(m, Eigen::Vector2d(5, 5), lo, hi);
    FAIL();
  } catch (const std::runtime_error& e) {
    EXPECT_THAT(e.what(), HasSubstr("cannot be reached"));
    EXPECT_THAT(e.what(), HasSubstr("steady-state outputs span"));
  }
}

// ---- terminal weight ----------------------------------------------------------------------------------

/// Checks P of eq. (mpc:P_matrix) independently and returns λ_max(P).
double CheckTerminalWeight(const Eigen::Matrix2d& A, double q, const std::string& label) {
  const DeltaTerminalWeight w = ComputeTerminalWeight(A, q);
  EXPECT_EQ(w.P(0, 1), 0.0) << label;
  EXPECT_EQ(w.P(1, 0), 0.0) << label;
  EXPECT_GT(w.P(0, 0), 0.0) << label;
  EXPECT_GT(w.P(1, 1), 0.0) << label;
  EXPECT_EQ(w.q, q);
  const Eigen::Matrix2d M = A.transpose() * w.P * A - w.P + q * Eigen::Matrix2d::Identity();
  const double lmax =
      Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d>(0.5 * (M + M.transpose())).eigenvalues().maxCoeff();
  EXPECT_LT(lmax, 0.0) << label;
  EXPECT_NEAR(w.lyapunov_max_eigenvalue, lmax, 1e-9 * w.P.maxCoeff()) << label;
  // Smallest λ_max(P): no diagonal P on a fine grid of p₂/p₁ does better (for each ratio t the
  // smallest admissible p₁ is q / λ_min(D_t − AᵀD_tA)).
  double grid_best = INFINITY;
  for (int k = -4000; k <= 4000; ++k) {
    const double t = std::pow(10.0, k / 1000.0);
    const Eigen::Matrix2d D = Eigen::Vector2d(1, t).asDiagonal();
    const Eigen::Matrix2d K = D - A.transpose() * D * A;
    const double g = Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d>(0.5 * (K + K.transpose())).eigenvalues().minCoeff();
    if (g > 0) grid_best = std::min(grid_best, q / g * std::max(1.0, t));
  }
  const double ours = w.P.diagonal().maxCoeff();
  // And every P ≻ 0 of eq. (mpc:P_matrix) has λ_max(P) > q / (1 − ρ²): take vᵀ(·)v with A v = ρ v.
  const double rho = SpectralRadius2(A);
  std::printf(
      "[%s] ρ(A_δ) = %.4f: P = diag(%.6g, %.6g), λ_max(A_δᵀPA_δ − P + qI) = %.3g, λ_max(P) = %.6g "
      "(grid best %.6g, lower bound q/(1−ρ²) = %.6g)\n",
      label.c_str(), rho, w.P(0, 0), w.P(1, 1), w.lyapunov_max_eigenvalue, ours, grid_best, q / (1 - rho * rho));
  EXPECT_LE(ours, grid_best * (1 + 2e-6)) << label;
  EXPECT_GT(ours, q / (1 - rho * rho)) << label;
  return ours;
}

TEST(TerminalWeight, DiagonalLyapunovMatrixForThePapersAndTheFixturesAdelta) {
  Eigen::Matrix2d paper;  // paper, Section "Identification" (docs/paper-notes.md#test-vector)
  paper << 0.819, 0.215, 0.502, 0.135;
  CheckTerminalWeight(paper, 1.0, "paper A_δ, q = 1");
  CheckTerminalWeight(paper, 3.5, "paper A_δ, q = 3.5");
  const LstmCertificate c = Certify(Fixture().model);
  EXPECT_NEAR(c.rho_A_delta, 0.95, 5e-3);
  CheckTerminalWeight(c.A_delta, 1.0, "fixture A_δ");
  // P scales with q (the condition is homogeneous in (P, q)).
  const double p1 = ComputeTerminalWeight(paper, 1.0).P(0, 0);
  EXPECT_NEAR(ComputeTerminalWeight(paper, 2.0).P(0, 0), 2 * p1, 1e-9 * p1);
  // Triangular A_δ (a₂₁ = 0), diagonal A_δ and one close to instability.
  Eigen::Matrix2d tri, diag, near;
  tri << 0.5, 0.3, 0.0, 0.6;
  diag << 0.4, 0.0, 0.0, 0.7;
  near << 0.9, 0.2, 0.3, 0.38;  // ρ = 0.9972
  CheckTerminalWeight(tri, 1.0, "triangular");
  CheckTerminalWeight(diag, 1.0, "diagonal");
  CheckTerminalWeight(near, 1.0, "ρ near 1");
}

TEST(TerminalWeight, RefusedWhenTheModelIsNotDeltaIss) {
  Eigen::Matrix2d unstable;
  unstable << 0.9, 0.3, 0.5, 0.2;  // ρ = 1.072
  try {
    ComputeTerminalWeight(unstable, 1.0);
    FAIL();
  } catch (const InputError& e) {
    EXPECT_THAT(e.what(), HasSubstr("not δISS: ρ(A_δ) = 1.07"));
  }
  Eigen::Matrix2d marginal;
  marginal << 1.0, 0.0, 0.0, 0.5;  // ρ = 1 exactly
  EXPECT_THROW(ComputeTerminalWeight(marginal, 1.0), InputError);
  Eigen::Matrix2d ok;
  ok << 0.5, 0.1, 0.1, 0.5;
  for (double q : {0.0, -1.0, std::nan(""), std::numeric_limits<double>::infinity()}) {
    try {
      ComputeTerminalWeight(ok, q);
      FAIL() << q;
    } catch (const std::invalid_argument& e) {
      EXPECT_THAT(e.what(), HasSubstr("q = λ_max(Q) > 0"));
    }
  }
}

// ---- controller ---------------------------------------------------------------------------------------

/// A fake solver: returns a distinct plan per call (within the bounds) or fails, as told; records
/// the (projected) warm start it was given.
class FakeSolver final : public MpcSolver {
 public:
  enum Mode { kFailEven, kFailOdd, kThrow, kNaN, kNever };
  explicit FakeSolver(Mode mode) : mode_(mode) {}
  int calls = 0;
  std::vector<Eigen::VectorXd> starts;
  std::vector<Eigen::VectorXd> plans;

  static Eigen::VectorXd PlanOf(int call, int nz) {
    Eigen::VectorXd z(nz);
    for (int i = 0; i < nz; ++i) z[i] = 0.9 * std::sin(1.3 * call + 0.7 * i);
    return z;
  }

 private:
  void DoSolve(MpcNlp& nlp, const MpcSolverBudget&, MpcSolveResult* r) override {
    ++calls;
    starts.push_back(r->z);
    const bool fail = (mode_ == kFailEven && calls % 2 == 0) || (mode_ == kFailOdd && calls % 2 == 1);
    if (mode_ == kThrow) throw std::runtime_error("fake solver exploded");
    if (mode_ == kNaN) {
      r->z.setConstant(NAN);
      r->status = MpcSolveStatus::kSolved;
      return;
    }
    if (fail) {
      r->status = MpcSolveStatus::kNumericalFailure;
      r->message = "fake failure on call " + std::to_string(calls);
      r->z.setConstant(0.123);  // a point that must not be applied
      return;
    }
    r->z = PlanOf(calls, nlp.num_variables());
    plans.push_back(r->z);
    r->status = MpcSolveStatus::kSolved;
    r->iterations = calls;
    r->message = "fake solve";  // every outcome carries a message (the seam refuses one without)
  }
  Mode mode_;
};

Eigen::VectorXd Shift(const Eigen::VectorXd& z) {
  Eigen::VectorXd s(z.size());
  s.head(z.size() - 1) = z.tail(z.size() - 1);
  s[z.size() - 1] = z[z.size() - 1];
  return s;
}

TEST(MpcController, WarmStartAndFallbackOnEveryOtherFailure) {
  const LstmModel& m = Fixture().model;
  FakeSolver solver(FakeSolver::kFailEven);
  MpcController ctrl(*test::AsModel(m), MpcSettings{}, &solver, MpcSolverBudget{});
  EXPECT_GT(ctrl.terminal_weight().P_chi(0, 0), 0);
  EXPECT_EQ(ctrl.terminal_weight().q, 1.0);  // λ_max(I)
  EXPECT_EQ(ctrl.plan().size(), 0);
  const ModelEquilibrium eq7 = ctrl.SetSetpoint(Vec1(NormalizedPh(7.0)));
  const Eigen::VectorXd chi = LstmSteadyState(m, Vec1(0.2));
  MpcStepRecord rec;

  // Step 1 (solve succeeds): started from ū·1, applies u(k|k).
  ASSERT_NO_THROW(ctrl.Step(chi, &rec));
  ASSERT_EQ(solver.starts.size(), 1u);
  EXPECT_LT((solver.starts[0] - Eigen::VectorXd::Constant(10, eq7.u[0])).norm(), 1e-15);
  const Eigen::VectorXd z1 = FakeSolver::PlanOf(1, 10);
  EXPECT_FALSE(rec.fallback);
  EXPECT_EQ(rec.status, MpcSolveStatus::kSolved);
  EXPECT_EQ(rec.u[0], z1[0]);
  EXPECT_EQ(ctrl.plan(), z1);
  EXPECT_TRUE(rec.message.empty());
  // The objective is f(z) re-evaluated by Solve (the controller's problem object is not const).
  MpcProblem& p = const_cast<MpcProblem&>(ctrl.problem());
  EXPECT_NEAR(rec.objective, p.Cost(z1.data(), nullptr), 1e-12 * (1 + rec.objective));

  // Step 2 (fails): warm start was the shifted plan; the fallback applies its first move u(k|k−1).
  ASSERT_NO_THROW(ctrl.Step(chi, &rec));
  EXPECT_EQ(solver.starts[1], Shift(z1));
  EXPECT_TRUE(rec.fallback);
  EXPECT_EQ(rec.status, MpcSolveStatus::kNumericalFailure);
  EXPECT_THAT(rec.message, HasSubstr("fake failure on call 2"));
  EXPECT_EQ(rec.u[0], z1[1]);
  EXPECT_EQ(ctrl.plan(), Shift(z1));

  // Step 3 (succeeds): started from the plan shifted once more.
  ASSERT_NO_THROW(ctrl.Step(chi, &rec));
  EXPECT_EQ(solver.starts[2], Shift(Shift(z1)));
  const Eigen::VectorXd z3 = FakeSolver::PlanOf(3, 10);
  EXPECT_FALSE(rec.fallback);
  EXPECT_EQ(rec.u[0], z3[0]);

  // A set-point change keeps the plan as the warm start; step 4 fails and walks along it.
  const ModelEquilibrium eq8 = ctrl.SetSetpoint(Vec1(NormalizedPh(8.0)));
  EXPECT_NE(eq8.u[0], eq7.u[0]);
  EXPECT_EQ(ctrl.equilibrium().u[0], eq8.u[0]);
  ASSERT_NO_THROW(ctrl.Step(chi, &rec));
  EXPECT_EQ(solver.starts[3], Shift(z3));
  EXPECT_TRUE(rec.fallback);
  EXPECT_EQ(rec.u[0], z3[1]);
  // The fallback's objective is J of the plan applied.
  EXPECT_NEAR(rec.objective, p.Cost(ctrl.plan().data(), nullptr), 1e-12);
  EXPECT_EQ(solver.calls, 4);
}

TEST(MpcController, FallbackWithoutAPlanAppliesUbarAndNeverThrows) {
  const LstmModel& m = Fixture().model;
  const Eigen::VectorXd chi = LstmSteadyState(m, Vec1(-0.3));
  for (FakeSolver::Mode mode : {FakeSolver::kFailOdd, FakeSolver::kThrow, FakeSolver::kNaN}) {
    FakeSolver solver(mode);
    MpcController ctrl(*test::AsModel(m), MpcSettings{}, &solver, MpcSolverBudget{});
    const ModelEquilibrium eq = ctrl.SetSetpoint(Vec1(NormalizedPh(6.5)));
    MpcStepRecord rec;
    ASSERT_NO_THROW(ctrl.Step(chi, &rec));
    EXPECT_TRUE(rec.fallback) << mode;
    EXPECT_EQ(rec.u[0], eq.u[0]) << mode;
    EXPECT_EQ(ctrl.plan(), Eigen::VectorXd::Constant(10, eq.u[0])) << mode;
    EXPECT_FALSE(rec.message.empty()) << mode;
    if (mode == FakeSolver::kThrow) {
      EXPECT_THAT(rec.message, HasSubstr("fake solver exploded"));
    }
    if (mode == FakeSolver::kNaN) {
      EXPECT_EQ(rec.status, MpcSolveStatus::kNumericalFailure);
    }
    for (int k = 0; k < 3; ++k) ASSERT_NO_THROW(ctrl.Step(chi, &rec));
  }
}

TEST(MpcController, StepIsAllocationFreeAfterTheFirstCall) {
#ifndef ISSMPC_MALLOC_COUNTER
  GTEST_SKIP() << "malloc counter not available in this build";
#else
  // A solver that allocates nothing: it returns the warm start (solved).
  class Echo final : public MpcSolver {
    void DoSolve(MpcNlp&, const MpcSolverBudget&, MpcSolveResult* r) override {
      r->status = MpcSolveStatus::kSolved;
      r->message = "echo";  // short: no allocation (and every outcome carries a message)
    }
  } solver;
  const LstmModel& m = Fixture().model;
  MpcController ctrl(*test::AsModel(m), MpcSettings{}, &solver, MpcSolverBudget{});
  ctrl.SetSetpoint(Vec1(NormalizedPh(7.5)));
  const Eigen::VectorXd chi = LstmSteadyState(m, Vec1(0.0));
  MpcStepRecord rec;
  ctrl.Step(chi, &rec);
  AllocationScope scope;
  for (int k = 0; k < 5; ++k) ctrl.Step(chi, &rec);
  EXPECT_EQ(scope.Stop(), 0);
  EXPECT_FALSE(rec.fallback);
#endif
}

TEST(MpcController, RejectsBadConstruction) {
  const LstmModel& m = Fixture().model;
  FakeSolver solver(FakeSolver::kNever);
  EXPECT_THROW(MpcController(*test::AsModel(m), MpcSettings{}, nullptr, MpcSolverBudget{}), std::invalid_argument);
  MpcSettings bad;
  bad.R = -Eigen::MatrixXd::Identity(1, 1);
  try {
    MpcController c(*test::AsModel(m), bad, &solver, MpcSolverBudget{});
    FAIL();
  } catch (const InputError& e) {
    EXPECT_THAT(e.what(), HasSubstr("mpc.R"));
  }
  MpcSolverBudget budget;
  budget.max_iterations = 0;
  EXPECT_THROW(MpcController(*test::AsModel(m), MpcSettings{}, &solver, budget), std::invalid_argument);
  // A model that is not δISS (large random weights: ρ(A_δ) ≥ 1) has no terminal weight of eq. (mpc:P_matrix).
  const LstmModel unstable = LstmModel::Random(7, 1, 1, 3, 3.0);
  ASSERT_GE(Certify(unstable).rho_A_delta, 1.0);
  try {
    MpcController c(*test::AsModel(unstable), MpcSettings{}, &solver, MpcSolverBudget{});
    FAIL();
  } catch (const InputError& e) {
    EXPECT_THAT(e.what(), HasSubstr("not δISS"));
  }
  MpcController ctrl(*test::AsModel(m), MpcSettings{}, &solver, MpcSolverBudget{});
  MpcStepRecord rec;
  EXPECT_THROW(ctrl.Step(Eigen::VectorXd::Zero(14), &rec), std::logic_error);  // no set-point yet
  try {
    ctrl.SetSetpoint(Vec1(4.0));
    FAIL();
  } catch (const std::runtime_error& e) {
    EXPECT_THAT(e.what(), HasSubstr("spans ["));
  }
  ctrl.SetSetpoint(Vec1(NormalizedPh(7.0)));
  EXPECT_THROW(ctrl.Step(Eigen::VectorXd::Zero(3), &rec), std::invalid_argument);
  EXPECT_THROW(ctrl.Step(Eigen::VectorXd::Zero(14), nullptr), std::invalid_argument);
}

/// Projected gradient with Armijo backtracking: enough to solve the small MPC problem in a test.
class ProjectedGradient final : public MpcSolver {
  void DoSolve(MpcNlp& nlp, const MpcSolverBudget& budget, MpcSolveResult* r) override {
    const int n = nlp.num_variables();
    Eigen::VectorXd g(n), trial(n), gt(n);
    double f = nlp.Cost(r->z.data(), g.data());
    double step = 0.05;
    for (int it = 0; it < budget.max_iterations; ++it) {
      r->iterations = it + 1;
      double ft = 0;
      for (int k = 0; k < 40; ++k, step *= 0.5) {
        trial = (r->z - step * g).cwiseMax(nlp.lower()).cwiseMin(nlp.upper());
        ft = nlp.Cost(trial.data(), gt.data());
        if (ft <= f - 1e-4 / step * (trial - r->z).squaredNorm()) break;
      }
      const double moved = (trial - r->z).lpNorm<Eigen::Infinity>();
      r->z = trial;
      g = gt;
      f = ft;
      step *= 4;
      if (moved < budget.tolerance) {
        r->status = MpcSolveStatus::kSolved;
        r->message = "step below the tolerance";
        return;
      }
    }
    r->status = MpcSolveStatus::kAcceptable;
    r->message = "iteration budget used up";
  }
};

TEST(MpcController, ClosedLoopOnTheModelReachesTheSetPoint) {
  // Thm 3 (nominal case: the plant is the LSTM, χ̂ = χ): the equilibrium of the new set-point is
  // asymptotically stable under the receding-horizon law, so y → ȳ.
  const LstmModel& m = Fixture().model;
  ProjectedGradient solver;
  MpcSolverBudget budget;
  budget.max_iterations = 300;
  budget.tolerance = 1e-9;
  MpcController ctrl(*test::AsModel(m), MpcSettings{}, &solver, budget);
  const ModelEquilibrium from = ctrl.SetSetpoint(Vec1(NormalizedPh(7.0)));
  const ModelEquilibrium to = ctrl.SetSetpoint(Vec1(NormalizedPh(8.0)));
  Eigen::VectorXd chi = from.chi, y(1);
  MpcStepRecord rec;
  int fallbacks = 0;
  double u_min = 1, u_max = -1;
  for (int k = 0; k < 80; ++k) {
    ctrl.Step(chi, &rec);
    fallbacks += rec.fallback;
    u_min = std::min(u_min, rec.u[0]);
    u_max = std::max(u_max, rec.u[0]);
    m.StepState(chi, rec.u, chi);
  }
  m.Output(chi.tail(7), y);
  std::printf(
      "closed loop pH 7 → 8 on the LSTM: after 80 steps |y − ȳ| = %.2e, |χ − χ̄|∞ = %.2e, u ∈ [%.3f, %.3f], "
      "%d fallbacks\n",
      std::abs(y[0] - to.y[0]), (chi - to.chi).lpNorm<Eigen::Infinity>(), u_min, u_max, fallbacks);
  EXPECT_LT(std::abs(y[0] - to.y[0]), 1e-3);
  EXPECT_GE(u_min, -1.0);
  EXPECT_LE(u_max, 1.0);
  EXPECT_EQ(fallbacks, 0);
}

}  // namespace
}  // namespace issmpc
