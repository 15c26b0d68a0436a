// Tests of observer/ukf (plugins/observer/ukf/ukf.cpp): the known answer — on a linear model through
// the model seam the unscented transform is exact, so the UKF must equal the Kalman filter, written out
// here from the textbook equations (predict, update) and not from the plugin, to 1e-8 over many steps,
// nominal and on the offset-free state [χ; d] — its refusals (option sizes, n + κ ≤ 0, the schema's
// ranges), its failure event (a covariance that is not positive definite keeps the estimate), the
// offset-free estimate of a constant output offset on the pH LSTM, and that the augmented update does
// not allocate. The generic observer tests (tests/observer_test.cpp) and the conformance suite
// (`issmpc conformance observer ukf`) run on it too.
#include <Eigen/Cholesky>
#include <Eigen/Core>
#include <Eigen/LU>
#include <Eigen/SVD>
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
#include "support/linear_model.h"
#include "support/malloc_counter.h"
#include "support/offset_check.h"
#include "test_util.h"

namespace issmpc {
namespace {

using issmpc::test::Contains;
using issmpc::test::KalmanFilter;
using issmpc::test::LinearModel;
using issmpc::test::LinearSystem;
using issmpc::test::List;
using issmpc::test::RandomSystem;

/// The ukf with options given as YAML text ("[a, b]" a list), checked against its schema.
std::unique_ptr<Observer> MakeUkf(const std::map<std::string, std::string>& kv) {
  const std::map<std::string, RawValue> raw = test::RawOptions(kv);
  const auto& d = test::BuildRegistry().Descriptor(PluginCategory::kObserver, "ukf");
  return test::BuildRegistry().Create<Observer>("ukf", ParseOptions(d.options, raw, "observers.ukf"));
}

/// Largest |χ̂_ukf − x̂_kf| (and |d̂_ukf − d̂_kf| offset-free) over `steps` samples of the noisy linear
/// system: state n = 6, n_u = 2, n_y = 2, a random excitation and a wrong initial estimate.
double KnownAnswerError(const std::map<std::string, std::string>& sigma_options, bool offset_free, int steps) {
  const int n = 6, nu = 2, ny = 2;
  const LinearSystem sys = RandomSystem(n, nu, ny, 7);
  const LinearModel model(sys.A, sys.B, sys.C, sys.b_y);
  Eigen::VectorXd q(n), r(ny), p0(n);
  q << 1e-4, 2e-4, 5e-5, 1e-3, 3e-4, 1e-4;
  r << 1e-2, 4e-3;
  p0 << 0.5, 0.2, 1.0, 0.3, 0.8, 0.1;
  const double qd = 1e-4, pd0 = 0.05;
  std::map<std::string, std::string> kv = sigma_options;
  kv["process_noise_variance"] = List(q);
  kv["measurement_noise_variance"] = List(r);
  kv["initial_covariance"] = List(p0);
  kv["output_disturbance_variance"] = std::to_string(qd);
  kv["output_disturbance_initial_variance"] = std::to_string(pd0);
  std::unique_ptr<Observer> ukf = MakeUkf(kv);
  Rng rng(11, 3);
  Eigen::VectorXd chi_hat0(n);
  for (int i = 0; i < n; ++i) chi_hat0[i] = rng.Uniform(-1.0, 1.0);
  const ObserverResult init = ukf->Initialize(model, chi_hat0);
  EXPECT_TRUE(init.ok()) << init.message;
  if (!init.ok()) return INFINITY;
  KalmanFilter kf = test::MakeKalmanFilter(sys, q, r, p0, qd, pd0, offset_free);
  kf.x.head(n) = chi_hat0;
  if (offset_free) {
    EXPECT_TRUE(ukf->EnableOutputDisturbance().ok());
  }
  // The "plant": the same system with process and measurement noise of the filter's covariances and a
  // constant output offset (which the nominal filter sees as noise it cannot explain).
  Eigen::VectorXd chi = Eigen::VectorXd::Zero(n), u(nu), y(ny), d(ny);
  d << 0.3, -0.2;
  double err = 0;
  for (int k = 0; k < steps; ++k) {
    for (int j = 0; j < nu; ++j) u[j] = rng.Uniform(-1.0, 1.0);
    y = sys.C * chi + sys.b_y + d;
    for (int j = 0; j < ny; ++j) y[j] += rng.Normal(0.0, std::sqrt(r[j]));
    const ObserverResult res = ukf->Update(u, y);
    EXPECT_TRUE(res.ok()) << res.message;
    if (!res.ok()) return INFINITY;
    kf.Step(u, y);
    err = std::max(err, (ukf->state() - kf.x.head(n)).lpNorm<Eigen::Infinity>());
    if (offset_free) err = std::max(err, (ukf->output_disturbance() - kf.x.tail(ny)).lpNorm<Eigen::Infinity>());
    chi = sys.A * chi + sys.B * u;
    for (int i = 0; i < n; ++i) chi[i] += rng.Normal(0.0, std::sqrt(q[i]));
  }
  return err;
}

// ---- the known answer: a linear model -------------------------------------------------------------

TEST(Ukf, EqualsTheKalmanFilterOnALinearModel) {
  const int steps = 500;
  // The defaults (α = 1e-3, β = 2, κ = 0: |W₀| ≈ 1e6), wide points (α = 1, β = 0: W₀ = 0) and Julier's κ = 3 − n
  // with a negative centre weight: the unscented transform of a linear map is exact for every choice.
  const std::vector<std::map<std::string, std::string>> choices = {
      {},
      {{"sigma_point_alpha", "1"}, {"sigma_point_beta", "0"}},
      {{"sigma_point_alpha", "0.5"}, {"sigma_point_kappa", "-3"}},
  };
  for (const auto& choice : choices) {
    for (bool offset_free : {false, true}) {
      const double err = KnownAnswerError(choice, offset_free, steps);
      std::string label = offset_free ? "offset-free" : "nominal";
      for (const auto& [k, v] : choice) label += " " + k + "=" + v;
      std::printf("[ known answer ] %-55s max |ukf - kf| over %d steps: %.3g\n", label.c_str(), steps, err);
      EXPECT_LT(err, 1e-8) << label;
    }
  }
}

// ---- refusals and failures ---------------------------------------------------------------------------

LstmModel Fixture() { return LoadModelFile(test::SourceDir() + "/tests/fixtures/ph_lstm_nx7.json").model; }

TEST(Ukf, DiagonalOptionsMustMatchTheModel) {
  std::unique_ptr<Observer> obs = MakeUkf({{"process_noise_variance", "[1e-6, 1e-6, 1e-6]"}});
  const ObserverResult r = obs->Initialize(*test::AsModel(Fixture()), Eigen::VectorXd::Zero(14));
  EXPECT_EQ(r.status, ObserverStatus::kInvalidInput);
  EXPECT_TRUE(Contains(r.message, "ukf: option process_noise_variance has 3 values; give 1")) << r.message;
  EXPECT_TRUE(Contains(r.message, "or 14 (one per state")) << r.message;
  EXPECT_FALSE(obs->initialized());
  std::unique_ptr<Observer> bad_r = MakeUkf({{"measurement_noise_variance", "[1e-4, 1e-4]"}});
  const ObserverResult rr = bad_r->Initialize(*test::AsModel(Fixture()), Eigen::VectorXd::Zero(14));
  EXPECT_EQ(rr.status, ObserverStatus::kInvalidInput);
  EXPECT_TRUE(Contains(rr.message, "measurement_noise_variance has 2 values")) << rr.message;
  EXPECT_TRUE(MakeUkf({{"measurement_noise_variance", "[2e-4]"}})
                  ->Initialize(*test::AsModel(Fixture()), Eigen::VectorXd::Zero(14))
                  .ok());
}

TEST(Ukf, KappaMustLeaveAPositiveSpread) {
  std::unique_ptr<Observer> obs = MakeUkf({{"sigma_point_kappa", "-14"}});
  const ObserverResult r = obs->Initialize(*test::AsModel(Fixture()), Eigen::VectorXd::Zero(14));
  EXPECT_EQ(r.status, ObserverStatus::kInvalidInput);
  EXPECT_TRUE(Contains(r.message,
                       "ukf: option sigma_point_kappa = -14 gives n + kappa = 0 for the model's n = 14 "
                       "states; n + kappa must be > 0"))
      << r.message;
  EXPECT_FALSE(obs->initialized());
  EXPECT_TRUE(MakeUkf({{"sigma_point_kappa", "-11"}})  // Julier's 3 − n
                  ->Initialize(*test::AsModel(Fixture()), Eigen::VectorXd::Zero(14))
                  .ok());
}

TEST(Ukf, SchemaRangesRefuseBadSigmaPointParameters) {
  for (const auto& [key, value] : std::vector<std::pair<std::string, std::string>>{{"sigma_point_alpha", "0"},
                                                                                   {"sigma_point_alpha", "1.5"},
                                                                                   {"sigma_point_beta", "-1"},
                                                                                   {"sigma_point_kappa", "1e4"}}) {
    try {
      MakeUkf({{key, value}});
      ADD_FAILURE() << key << " = " << value << " was accepted";
    } catch (const InputError& e) {
      EXPECT_TRUE(Contains(e.what(), "'observers.ukf." + key + "'")) << e.what();
      EXPECT_TRUE(Contains(e.what(), "is out of range: must be")) << e.what();
    }
  }
}

// A = 0 and Q = 0: after one update the state is known exactly, P(k|k) = 0 has no Cholesky factor, and the
// update fails as an event (kNumericalFailure) that keeps the estimate; Reset restores P0.
TEST(Ukf, ACovarianceThatIsNotPositiveDefiniteIsAFailureThatKeepsTheEstimate) {
  const LinearModel model(Eigen::MatrixXd::Zero(2, 2), Eigen::MatrixXd::Ones(2, 1), Eigen::MatrixXd::Identity(1, 2),
                          Eigen::VectorXd::Zero(1));
  std::unique_ptr<Observer> ukf = MakeUkf({{"process_noise_variance", "[0]"}});
  ASSERT_TRUE(ukf->Initialize(model, Eigen::VectorXd::Zero(2)).ok());
  const Eigen::VectorXd u = Eigen::VectorXd::Constant(1, 0.5), y = Eigen::VectorXd::Constant(1, 0.1);
  ASSERT_TRUE(ukf->Update(u, y).ok());  // P(1|0) = A P Aᵀ + Q = 0
  const Eigen::VectorXd before = ukf->state();
  const ObserverResult r = ukf->Update(u, y);
  EXPECT_EQ(r.status, ObserverStatus::kNumericalFailure);
  EXPECT_TRUE(Contains(r.message, "ukf: the covariance P(k|k) is not positive definite")) << r.message;
  EXPECT_TRUE(Contains(r.message, "the previous estimate and covariance are kept")) << r.message;
  EXPECT_EQ(ukf->state(), before);
  ASSERT_TRUE(ukf->Reset(before).ok());  // the closed loop's recovery: P = P0 again
  EXPECT_TRUE(ukf->Update(u, y).ok());
}

// ---- offset-free on the pH LSTM ------------------------------------------------------------------------

// The model is its own plant and the measurement carries a constant offset d = 0.05 (normalised, no
// noise): the UKF on [χ; d], started at the true state, must find d̂ = 0.05 and keep χ̂ on the model's
// trajectory (as the EKF does, tests/offset_free_test.cpp).
TEST(Ukf, OnTheAugmentedStateFindsAConstantOutputOffset) {
  EXPECT_EQ(MakeUkf({})->EnableOutputDisturbance().status,
            ObserverStatus::kInvalidInput);  // before Initialize
  std::unique_ptr<Observer> ukf = MakeUkf({});
  test::ExpectFindsAConstantOutputOffset(ukf.get(), *test::AsModel(Fixture()));
}

// ---- next to the EKF on the pH LSTM ----------------------------------------------------------------------

// The fixture as its own plant, from a wrong initial estimate, with the paper's measurement noise (std
// 0.0128 normalised): both filters converge, and with α = 1e-3 the UKF's points are local, so its
// estimate stays within 1e-4 of the EKF's (they differ by the second-order terms of the transform).
TEST(Ukf, OnThePhLstmItTracksLikeTheEkf) {
  const auto model = test::AsModel(Fixture());
  std::unique_ptr<Observer> ukf = MakeUkf({});
  std::unique_ptr<Observer> ekf = test::BuildRegistry().CreateWithDefaults<Observer>("ekf");
  Eigen::VectorXd chi = Eigen::VectorXd::Zero(14), y(1), u(1), next(14);
  const Eigen::VectorXd chi_hat0 = Eigen::VectorXd::Constant(14, 0.3);
  ASSERT_TRUE(ukf->Initialize(*model, chi_hat0).ok());
  ASSERT_TRUE(ekf->Initialize(*model, chi_hat0).ok());
  Rng rng(3, 9);
  double gap = 0, se_ukf = 0, se_ekf = 0;
  const int steps = 600, settle = 200;
  for (int k = 0; k < steps; ++k) {
    u[0] = 0.6 * std::sin(0.015 * k);
    model->Output(chi, y);
    y[0] += rng.Normal(0.0, 0.0128);
    ASSERT_TRUE(ukf->Update(u, y).ok());
    ASSERT_TRUE(ekf->Update(u, y).ok());
    model->Step(chi, u, next);
    chi = next;
    if (k < settle) continue;
    gap = std::max(gap, (ukf->state() - ekf->state()).lpNorm<Eigen::Infinity>());
    model->Output(chi, y);  // the noise-free y(k+1), which ŷ(k+1) estimates
    se_ukf += (ukf->output() - y).squaredNorm();
    se_ekf += (ekf->output() - y).squaredNorm();
  }
  const double rms_ukf = std::sqrt(se_ukf / (steps - settle)), rms_ekf = std::sqrt(se_ekf / (steps - settle));
  std::printf("[ pH LSTM ] after %d samples: max |ukf - ekf| = %.3g; output error RMS ukf %.3g, ekf %.3g\n", settle,
              gap, rms_ukf, rms_ekf);
  EXPECT_LT(gap, 1e-4);
  EXPECT_LT(rms_ukf, 1.2 * rms_ekf + 1e-4);
}

// ---- the sigma-point parameters: a survey (docs/design-notes/ukf.md) -------------------------------------

/// One run of `obs` with the fixture as its own plant: from the state 50 samples of a seeded piecewise
/// input reach, the estimate from 0, the paper's measurement noise; the RMS of ‖χ̂ − χ‖∞ over samples
/// [0, 100) (the transient) and [100, T), and whether every update succeeded.
struct SurveyRun {
  double transient_rms = 0, settled_rms = 0;
  int failures = 0;
};

SurveyRun RunSurvey(Observer* obs, const RecurrentModel& model, std::uint64_t seed) {
  Rng rng(seed, 17);
  Eigen::VectorXd chi = Eigen::VectorXd::Zero(14), u(1), y(1), next(14);
  for (int k = 0; k < 50; ++k) {
    u[0] = rng.Uniform(-1.0, 1.0);
    model.Step(chi, u, next);
    chi = next;
  }
  SurveyRun r;
  EXPECT_TRUE(obs->Initialize(model, Eigen::VectorXd::Zero(14)).ok());
  const int steps = 600, transient = 100;
  double level = 0;
  for (int k = 0; k < steps; ++k) {
    if (k % 40 == 0) level = rng.Uniform(-0.8, 0.8);
    u[0] = level;
    model.Output(chi, y);
    y[0] += rng.Normal(0.0, 0.0128);
    if (!obs->Update(u, y).ok()) ++r.failures;
    model.Step(chi, u, next);
    chi = next;
    const double e2 = std::pow((obs->state() - chi).lpNorm<Eigen::Infinity>(), 2);
    (k < transient ? r.transient_rms : r.settled_rms) += e2 / (k < transient ? transient : steps - transient);
  }
  r.transient_rms = std::sqrt(r.transient_rms);
  r.settled_rms = std::sqrt(r.settled_rms);
  return r;
}

TEST(Ukf, DISABLED_SigmaPointSurvey) {
  const auto model = test::AsModel(Fixture());
  struct Choice {
    const char* label;
    std::map<std::string, std::string> options;
  };
  const std::vector<Choice> choices = {
      {"ekf (baseline)", {}},
      {"ukf alpha=1e-3 beta=2 kappa=0 (default)", {}},
      {"ukf alpha=1e-2", {{"sigma_point_alpha", "0.01"}}},
      {"ukf alpha=0.1", {{"sigma_point_alpha", "0.1"}}},
      {"ukf alpha=0.5", {{"sigma_point_alpha", "0.5"}}},
      {"ukf alpha=1", {{"sigma_point_alpha", "1"}}},
      {"ukf alpha=1 beta=0 (all weights >= 0)", {{"sigma_point_alpha", "1"}, {"sigma_point_beta", "0"}}},
      {"ukf alpha=1 kappa=3-n (Julier)", {{"sigma_point_alpha", "1"}, {"sigma_point_kappa", "-11"}}},
  };
  for (const Choice& c : choices) {
    std::vector<double> transient, settled;
    int failures = 0;
    for (std::uint64_t seed = 1; seed <= 10; ++seed) {
      std::unique_ptr<Observer> obs =
          c.label[0] == 'e' ? test::BuildRegistry().CreateWithDefaults<Observer>("ekf") : MakeUkf(c.options);
      const SurveyRun r = RunSurvey(obs.get(), *model, seed);
      transient.push_back(r.transient_rms);
      settled.push_back(r.settled_rms);
      failures += r.failures;
    }
    auto mean = [](const std::vector<double>& v) {
      double s = 0;
      for (double x : v) s += x;
      return s / static_cast<double>(v.size());
    };
    std::printf("[ survey ] %-42s RMS |chi_hat - chi|_inf: transient %.4f, settled %.5f; failures %d (10 runs)\n",
                c.label, mean(transient), mean(settled), failures);
  }
}

// ---- allocation ------------------------------------------------------------------------------------------

TEST(Ukf, TheAugmentedUpdateDoesNotAllocate) {
#ifndef ISSMPC_MALLOC_COUNTER
  GTEST_SKIP() << "malloc counting is off under sanitizers";
#else
  const auto model = test::AsModel(Fixture());
  std::unique_ptr<Observer> ukf = MakeUkf({});
  ASSERT_TRUE(ukf->Initialize(*model, Eigen::VectorXd::Zero(14)).ok());
  ASSERT_TRUE(ukf->EnableOutputDisturbance().ok());
  const Eigen::VectorXd u = Eigen::VectorXd::Constant(1, 0.2), y = Eigen::VectorXd::Constant(1, 0.1);
  ASSERT_TRUE(ukf->Update(u, y).ok());
  bool ok = true;
  const long n = test::CountAllocations([&] {
    for (int k = 0; k < 10; ++k) ok = ukf->Update(u, y).ok() && ok;
  });
  EXPECT_TRUE(ok);
  EXPECT_EQ(n, 0);
#endif
}

}  // namespace
}  // namespace issmpc
