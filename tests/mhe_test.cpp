// Tests of observer/mhe (plugins/observer/mhe/): the known answer — on a linear model through the model seam,
// moving-horizon estimation with the ekf arrival cost is the Kalman filter (the batch least squares of a window
// whose prior is the filter's ends at the filter's estimate), checked against the textbook filter of
// tests/support/linear_model.h to 1e-8 over many slides of the window, with process noise and with the
// initial state as the only decision (the filter then with Q = 0), nominal and offset-free, for every solver
// that reaches it; its refusals; its failure event; a constant output offset on the pH LSTM; and that an
// update allocates nothing once the window is full. The generic observer tests (tests/observer_test.cpp)
// and `issmpc conformance observer mhe` run on it too.
#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <map>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include <gtest/gtest.h>

#include "issmpc/error.h"
#include "issmpc/lstm_io.h"
#include "issmpc/model.h"
#include "issmpc/observer.h"
#include "issmpc/options.h"
#include "issmpc/rng.h"
#include "mhe_problem.h"
#include "support/linear_model.h"
#include "support/malloc_counter.h"
#include "support/offset_check.h"
#include "test_util.h"

namespace issmpc {
namespace {

using test::Contains;
using test::KalmanFilter;
using test::LinearModel;
using test::LinearSystem;
using test::List;
using test::RandomSystem;

std::unique_ptr<Observer> MakeMhe(const std::map<std::string, std::string>& kv) {
  const std::map<std::string, RawValue> raw = test::RawOptions(kv);
  const auto& d = test::BuildRegistry().Descriptor(PluginCategory::kObserver, "mhe");
  return test::BuildRegistry().Create<Observer>("mhe", ParseOptions(d.options, raw, "observers.mhe"));
}

struct KnownAnswerCase {
  std::string solver = "projected_newton";
  std::string tolerance = "1e-8";  // the plugin's default
  bool process_noise = true;
  bool offset_free = false;
  int window = 5;
};

/// Largest |χ̂_mhe − x̂_kf| (and of d̂) over `steps` samples of a noisy linear system (n = 4, n_u = 2,
/// n_y = 2, a random excitation and a wrong initial estimate). Without process noise as a decision the
/// plant and the filter have Q = 0.
double KnownAnswerError(const KnownAnswerCase& c, int steps) {
  const int n = 4, nu = 2, ny = 2;
  const LinearSystem sys = RandomSystem(n, nu, ny, 7);
  const LinearModel model(sys.A, sys.B, sys.C, sys.b_y);
  Eigen::VectorXd q(n), r(ny), p0(n);
  q << 1e-3, 2e-3, 5e-4, 1e-3;
  if (!c.process_noise) q.setZero();
  r << 1e-2, 4e-3;
  p0 << 0.5, 0.2, 1.0, 0.3;
  const double qd = c.process_noise ? 1e-4 : 0.0, pd0 = 0.05;
  std::unique_ptr<Observer> mhe = MakeMhe({{"process_noise_variance", List(q)},
                                           {"measurement_noise_variance", List(r)},
                                           {"initial_covariance", List(p0)},
                                           {"output_disturbance_variance", std::to_string(qd)},
                                           {"output_disturbance_initial_variance", std::to_string(pd0)},
                                           {"decision_variables", c.process_noise ? "process_noise" : "initial_state"},
                                           {"horizon_steps", std::to_string(c.window)},
                                           {"arrival_cost", c.process_noise ? "ekf" : "fixed"},
                                           {"solver_tolerance", c.tolerance},
                                           {"solver", c.solver}});
  Rng rng(11, 3);
  Eigen::VectorXd chi_hat0(n);
  for (int i = 0; i < n; ++i) chi_hat0[i] = rng.Uniform(-1.0, 1.0);
  const ObserverResult init = mhe->Initialize(model, chi_hat0);
  EXPECT_TRUE(init.ok()) << init.message;
  if (!init.ok()) return INFINITY;
  if (c.offset_free) EXPECT_TRUE(mhe->EnableOutputDisturbance().ok());
  KalmanFilter kf = test::MakeKalmanFilter(sys, q, r, p0, qd, pd0, c.offset_free);
  kf.x.head(n) = chi_hat0;
  Eigen::VectorXd chi = Eigen::VectorXd::Zero(n), u(nu), y(ny), d(ny);
  d << 0.3, -0.2;  // a constant output offset (noise the nominal estimators cannot explain)
  double err = 0;
  for (int k = 0; k < steps; ++k) {
    for (int j = 0; j < nu; ++j) u[j] = rng.Uniform(-1.0, 1.0);
    y = sys.C * chi + sys.b_y + d;
    for (int j = 0; j < ny; ++j) y[j] += rng.Normal(0.0, std::sqrt(r[j]));
    const ObserverResult res = mhe->Update(u, y);
    EXPECT_TRUE(res.ok()) << "sample " << k << ": " << res.message;
    if (!res.ok()) return INFINITY;
    kf.Step(u, y);
    err = std::max(err, (mhe->state() - kf.x.head(n)).lpNorm<Eigen::Infinity>());
    if (c.offset_free) err = std::max(err, (mhe->output_disturbance() - kf.x.tail(ny)).lpNorm<Eigen::Infinity>());
    chi = sys.A * chi + sys.B * u;
    for (int i = 0; i < n; ++i) chi[i] += rng.Normal(0.0, std::sqrt(q[i]));
  }
  return err;
}

// ---- the window's NLP: derivatives ---------------------------------------------------------------------

/// ‖r‖² = Cost, 2 Jᵀ r = the adjoint gradient, and J against central differences of r, on the pH LSTM
/// (n_s = 14, + 1 offset-free) with a window of 4 of 6 samples (slid), process noise and not.
TEST(MheProblem, DerivativesMatchFiniteDifferences) {
  const auto model = test::AsModel(LoadModelFile(test::SourceDir() + "/tests/fixtures/ph_lstm_nx7.json").model);
  Rng rng(5, 1);
  for (bool process : {true, false}) {
    for (int nd : {0, 1}) {
      issmpc_mhe::MheProblem p(*model, 4, process, nd);
      const int n = p.filter_dim();
      Eigen::VectorXd w(n), q(n), box = Eigen::VectorXd::Constant(n, 5.0), prior(n);
      for (int i = 0; i < n; ++i) {
        q[i] = rng.Uniform(1.0, 30.0);
        prior[i] = rng.Uniform(-0.5, 0.5);
      }
      p.SetWeights(Eigen::VectorXd::Constant(1, 20.0), q);
      p.SetBounds(-box, box, box);
      Eigen::MatrixXd inv = Eigen::MatrixXd::Identity(n, n) * 2.0;
      inv(n - 1, 0) = 0.3;  // lower triangular
      p.SetArrival(prior, inv);
      for (int k = 0; k < 6; ++k) {
        p.Push(Eigen::VectorXd::Constant(1, rng.Uniform(-1, 1)), Eigen::VectorXd::Constant(1, rng.Uniform(-1, 1)));
      }
      const int nz = p.num_variables(), m = p.num_residuals();
      ASSERT_EQ(nz, process ? 4 * n : n);
      ASSERT_EQ(m, n + 4 + (process ? 3 * n : 0));
      Eigen::VectorXd z(nz), r(m), g(nz), rp(m), rm(m);
      for (int i = 0; i < nz; ++i) z[i] = rng.Uniform(-0.3, 0.3);
      Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> J(m, nz);
      p.Residuals(z.data(), r.data(), J.data());
      const double f = p.Cost(z.data(), g.data());
      EXPECT_NEAR(f, r.squaredNorm(), 1e-12 * (1 + f));
      EXPECT_LT((g - 2.0 * J.transpose() * r).lpNorm<Eigen::Infinity>(), 1e-9 * (1 + g.lpNorm<Eigen::Infinity>()));
      p.Residuals(z.data(), rp.data(), nullptr);
      EXPECT_LT((rp - r).lpNorm<Eigen::Infinity>(),
                1e-12 * (1 + r.lpNorm<Eigen::Infinity>()));  // Forward vs ForwardJacobians
      double worst = 0;
      const double h = 1e-6;
      for (int j = 0; j < nz; ++j) {
        Eigen::VectorXd zp = z, zm = z;
        zp[j] += h;
        zm[j] -= h;
        p.Residuals(zp.data(), rp.data(), nullptr);
        p.Residuals(zm.data(), rm.data(), nullptr);
        worst = std::max(worst, ((rp - rm) / (2 * h) - J.col(j)).lpNorm<Eigen::Infinity>());
      }
      EXPECT_LT(worst, 1e-6) << (process ? "process noise" : "initial state") << ", nd = " << nd;
    }
  }
}

// ---- the known answer: a linear model -------------------------------------------------------------

// With process noise as a decision and the ekf arrival cost, over 55 slides of a window of 5. With the initial
// state as the only decision the model is trusted inside the window, which is the Kalman filter with Q = 0 as
// long as the window has not slid (full information from the filter's P0: arrival_cost fixed, a window of 60);
// once it slides the ekf arrival cost needs Q > 0 (with Q = 0 its covariance collapses).
TEST(Mhe, EqualsTheKalmanFilterOnALinearModel) {
  const int steps = 60;
  for (bool process_noise : {true, false}) {
    for (bool offset_free : {false, true}) {
      KnownAnswerCase c;
      c.process_noise = process_noise;
      c.offset_free = offset_free;
      c.window = process_noise ? 5 : steps;
      const double err = KnownAnswerError(c, steps);
      std::printf("[ known answer ] projected_newton %-14s %-11s M = %2d, max |mhe - kf| over %d steps: %.3g\n",
                  process_noise ? "process_noise" : "initial_state", offset_free ? "offset-free" : "nominal", c.window,
                  steps, err);
      EXPECT_LT(err, 1e-8) << (process_noise ? "process noise" : "initial state")
                           << (offset_free ? ", offset-free" : "");
    }
  }
}

// The other solvers of the seam on the same problem (process noise, 25 slides): Ipopt at the default tolerance;
// Ceres' function-decrease test stops 4e-6 short in the estimate at 1e-8, so it runs at 1e-14.
TEST(Mhe, EqualsTheKalmanFilterWithCeresAndIpopt) {
  for (const auto& [solver, tolerance] :
       std::vector<std::pair<std::string, std::string>>{{"ceres", "1e-14"}, {"ipopt", "1e-8"}}) {
    if (!test::BuildRegistry().Has(PluginCategory::kMpcSolver, solver)) {
      std::printf("[ known answer ] %s: not built, skipped\n", solver.c_str());
      continue;
    }
    KnownAnswerCase c;
    c.solver = solver;
    c.tolerance = tolerance;
    const double err = KnownAnswerError(c, 30);
    std::printf("[ known answer ] %-16s process_noise  nominal     M =  5, max |mhe - kf| over 30 steps: %.3g\n",
                solver.c_str(), err);
    EXPECT_LT(err, 1e-8) << solver;
  }
}

// ---- refusals and failures ---------------------------------------------------------------------------

LstmModel Fixture() { return LoadModelFile(test::SourceDir() + "/tests/fixtures/ph_lstm_nx7.json").model; }

TEST(Mhe, AnUnknownSolverIsRefusedWithTheKnownOnes) {
  try {
    MakeMhe({{"solver", "projected_newtn"}});
    ADD_FAILURE() << "an unknown solver was accepted";
  } catch (const InputError& e) {
    EXPECT_TRUE(Contains(e.what(), "observer mhe: option solver: unknown mpc_solver plugin 'projected_newtn'"))
        << e.what();
    EXPECT_TRUE(Contains(e.what(), "did you mean 'projected_newton'")) << e.what();
  }
}

TEST(Mhe, ProcessNoiseAsDecisionNeedsAPositiveVariance) {
  std::unique_ptr<Observer> obs = MakeMhe({{"process_noise_variance", "[0]"}, {"arrival_cost", "fixed"}});
  const ObserverResult r = obs->Initialize(*test::AsModel(Fixture()), Eigen::VectorXd::Zero(14));
  EXPECT_EQ(r.status, ObserverStatus::kInvalidInput);
  EXPECT_TRUE(Contains(r.message, "decision_variables: process_noise weighs the process noise by its inverse"))
      << r.message;
  EXPECT_FALSE(obs->initialized());
  // The ekf arrival cost adds Q to its covariance: without it the covariance collapses.
  const ObserverResult ekf = MakeMhe({{"process_noise_variance", "[0]"}, {"decision_variables", "initial_state"}})
                                 ->Initialize(*test::AsModel(Fixture()), Eigen::VectorXd::Zero(14));
  EXPECT_EQ(ekf.status, ObserverStatus::kInvalidInput);
  EXPECT_TRUE(Contains(ekf.message, "arrival_cost: ekf adds it to the arrival cost's covariance")) << ekf.message;
  EXPECT_TRUE(
      MakeMhe({{"process_noise_variance", "[0]"}, {"decision_variables", "initial_state"}, {"arrival_cost", "fixed"}})
          ->Initialize(*test::AsModel(Fixture()), Eigen::VectorXd::Zero(14))
          .ok());
}

TEST(Mhe, DiagonalOptionsMustMatchTheModel) {
  std::unique_ptr<Observer> obs = MakeMhe({{"initial_covariance", "[0.1, 0.1]"}});
  const ObserverResult r = obs->Initialize(*test::AsModel(Fixture()), Eigen::VectorXd::Zero(14));
  EXPECT_EQ(r.status, ObserverStatus::kInvalidInput);
  EXPECT_TRUE(Contains(r.message, "mhe: option initial_covariance has 2 values; give 1")) << r.message;
}

TEST(Mhe, SchemaRangesRefuseBadOptions) {
  for (const auto& [key, value] : std::vector<std::pair<std::string, std::string>>{{"horizon_steps", "0"},
                                                                                   {"horizon_steps", "201"},
                                                                                   {"solver_tolerance", "0"},
                                                                                   {"solver_max_time_s", "-1"},
                                                                                   {"solver_max_iterations", "0"},
                                                                                   {"arrival_cost", "smoothing"},
                                                                                   {"decision_variables", "both"}}) {
    try {
      MakeMhe({{key, value}});
      ADD_FAILURE() << key << " = " << value << " was accepted";
    } catch (const InputError& e) {
      EXPECT_TRUE(Contains(e.what(), "'observers.mhe." + key + "'")) << e.what();
    }
  }
}

// A solve that overruns its time limit is not usable: the update fails as an event that keeps the estimate
// (the closed loop then recovers with the model's prediction and Reset), and the observer goes on.
TEST(Mhe, AnUnusableSolveIsAFailureThatKeepsTheEstimate) {
  std::unique_ptr<Observer> mhe = MakeMhe({{"solver_max_time_s", "1e-9"}});
  const auto model = test::AsModel(Fixture());
  ASSERT_TRUE(mhe->Initialize(*model, Eigen::VectorXd::Zero(14)).ok());
  const Eigen::VectorXd before = mhe->state();
  const ObserverResult r = mhe->Update(Eigen::VectorXd::Constant(1, 0.3), Eigen::VectorXd::Constant(1, 0.5));
  EXPECT_EQ(r.status, ObserverStatus::kNumericalFailure);
  EXPECT_TRUE(Contains(r.message, "mhe: the window's solve by projected_newton was not usable (time_limit"))
      << r.message;
  EXPECT_TRUE(Contains(r.message, "the previous estimate is kept")) << r.message;
  EXPECT_EQ(mhe->state(), before);
  EXPECT_TRUE(mhe->Reset(before).ok());
}

TEST(Mhe, NamesItsSolverAsAnInnerPlugin) {
  const auto inner = MakeMhe({{"solver", "ceres"}})->InnerPlugins();
  ASSERT_EQ(inner.size(), 1u);
  EXPECT_EQ(inner[0].first, PluginCategory::kMpcSolver);
  EXPECT_EQ(inner[0].second, "ceres");
}

// ---- offset-free on the pH LSTM ------------------------------------------------------------------------

// The model is its own plant and the measurement carries a constant offset d = 0.05 (normalised, no noise):
// the MHE on [χ; d], started at the true state, must find d̂ = 0.05 and keep χ̂ on the model's trajectory.
TEST(Mhe, OnTheAugmentedStateFindsAConstantOutputOffset) {
  std::unique_ptr<Observer> mhe = MakeMhe({});
  test::ExpectFindsAConstantOutputOffset(mhe.get(), *test::AsModel(Fixture()));
}

// ---- allocation ----------------------------------------------------------------------------------------

// Once the window is full, an update with projected_newton (which claims allocation-free solves) allocates
// nothing, with process noise and offset-free: the window's problem and every work array are sized up front.
TEST(Mhe, AnUpdateAllocatesNothingOnceTheWindowIsFull) {
#ifndef ISSMPC_MALLOC_COUNTER
  GTEST_SKIP() << "malloc counting is off under sanitizers";
#else
  const auto model = test::AsModel(Fixture());
  for (bool offset_free : {false, true}) {
    std::unique_ptr<Observer> mhe = MakeMhe({});
    ASSERT_TRUE(mhe->Initialize(*model, Eigen::VectorXd::Zero(14)).ok());
    if (offset_free) ASSERT_TRUE(mhe->EnableOutputDisturbance().ok());
    const Eigen::VectorXd u = Eigen::VectorXd::Constant(1, 0.2), y = Eigen::VectorXd::Constant(1, 0.1);
    for (int k = 0; k < 12; ++k) ASSERT_TRUE(mhe->Update(u, y).ok());  // M = 10: full, and slid twice
    bool ok = true;
    const long n = test::CountAllocations([&] {
      for (int k = 0; k < 10; ++k) ok = mhe->Update(u, y).ok() && ok;
    });
    EXPECT_TRUE(ok);
    EXPECT_EQ(n, 0) << (offset_free ? "offset-free" : "nominal");
  }
#endif
}

}  // namespace
}  // namespace issmpc
