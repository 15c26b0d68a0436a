// Tests of the observer seam (framework/src/observer.cpp) and of the observer plugins open_loop,
// lstm_observer (the paper's eq. (obsv:model) with Prop. 3's gains), ekf, ukf (its known answer and
// refusals: tests/ukf_test.cpp) and mhe (tests/mhe_test.cpp).
// The plant is the LSTM itself (no model–plant mismatch), as Thm 3 assumes: the fixture model
// tests/fixtures/ph_lstm_nx7.json (certified, ρ(A_δ) = 0.95) and random δISS networks.
// Â is recomputed here from the paper's formulas (eqs. obsv:A_hat–obsv:alpha_hat, docs/paper-notes.md#sigma-bar-norms
// and docs/paper-notes.md#observer-alpha-hat), independently of the plugin's code.
#include "issmpc/observer.h"

#include <Eigen/Core>
#include <Eigen/Eigenvalues>
#include <Eigen/LU>
#include <Eigen/SVD>
#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdio>
#include <cstring>
#include <functional>
#include <limits>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "issmpc/certificate.h"
#include "issmpc/lstm.h"
#include "issmpc/lstm_io.h"
#include "issmpc/options.h"
#include "issmpc/rng.h"
#include "support/malloc_counter.h"
#include "test_util.h"

namespace issmpc {
namespace {

using issmpc::test::Contains;

const std::vector<std::string> kObservers = {"open_loop", "lstm_observer", "ekf", "ukf", "mhe"};

LstmModel Fixture() { return LoadModelFile(test::SourceDir() + "/tests/fixtures/ph_lstm_nx7.json").model; }

/// A random δISS network: random weights shrunk until r1, r2 < −0.05 (as TrainingProblem::InitialModel).
LstmModel RandomDeltaIss(int nx, std::uint64_t seed, int ny = 1) {
  LstmModel m = LstmModel::Random(nx, 1, ny, seed, 0.5);
  for (int k = 0; k < 60; ++k) {
    const LstmCertificate c = Certify(m);
    if (c.r1 < -0.05 && c.r2 < -0.05) break;
    m.W *= 0.85;
    m.U *= 0.85;
    m.b *= 0.85;
  }
  m.C *= 2.0;  // an output that sees ξ clearly (Random draws C in ±0.5/√… like the weights)
  EXPECT_TRUE(Certify(m).delta_iss);
  return m;
}

/// Seeded piecewise-constant input in [−1, 1] (MPRS-like: levels uniform, holds of 5–30 samples).
Eigen::MatrixXd PiecewiseConstant(int T, int nu, std::uint64_t seed) {
  Rng rng(seed, 11);
  Eigen::MatrixXd u(T, nu);
  for (int c = 0; c < nu; ++c) {
    int k = 0;
    while (k < T) {
      const double level = rng.Uniform(-1.0, 1.0);
      const int hold = static_cast<int>(rng.UniformInt(5, 30));
      for (int j = 0; j < hold && k < T; ++j, ++k) u(k, c) = level;
    }
  }
  return u;
}

/// A random state in the LSTM's invariant box: |x_j| < 1, |ξ_j| < 1.
Eigen::VectorXd RandomState(int nx, std::uint64_t seed) {
  Rng rng(seed, 23);
  Eigen::VectorXd chi(2 * nx);
  for (int j = 0; j < 2 * nx; ++j) chi[j] = rng.Uniform(-0.9, 0.9);
  return chi;
}

/// A state the LSTM reaches from 0 (inside its invariant set |x_j| ≤ x_bound, |ξ_j| < 1, as the
/// proof of Thm 3 assumes of the plant): 50 steps of a seeded piecewise-constant input.
Eigen::VectorXd ReachedState(const LstmModel& m, std::uint64_t seed) {
  const Eigen::MatrixXd u = PiecewiseConstant(50, m.nu(), seed);
  Eigen::VectorXd chi = Eigen::VectorXd::Zero(m.state_dim());
  for (int k = 0; k < u.rows(); ++k) m.StepState(chi, u.row(k).transpose(), chi);
  return chi;
}

/// ‖χ(k) − χ̂(k)‖₂, k = 0..T, with the model as the plant from chi_true0 and the observer from chi_hat0.
std::vector<double> EstimationError(Observer* obs, const LstmModel& m, const Eigen::MatrixXd& u,
                                    const Eigen::VectorXd& chi_true0, const Eigen::VectorXd& chi_hat0) {
  const ObserverResult init = obs->Initialize(*test::AsModel(m), chi_hat0);
  EXPECT_TRUE(init.ok()) << init.message;
  if (!init.ok()) return {};
  Eigen::VectorXd chi = chi_true0, y(m.ny()), uk(m.nu());
  std::vector<double> err;
  for (int k = 0; k < u.rows(); ++k) {
    err.push_back((chi - obs->state()).norm());
    m.Output(chi.tail(m.nx()), y);
    uk = u.row(k).transpose();
    const ObserverResult r = obs->Update(uk, y);
    EXPECT_TRUE(r.ok()) << r.message;
    m.StepState(chi, uk, chi);
  }
  err.push_back((chi - obs->state()).norm());
  return err;
}

/// First k from which the error stays below `tol` (err.size() if never).
int StepsToReach(const std::vector<double>& err, double tol) {
  int k = static_cast<int>(err.size());
  while (k > 0 && err[k - 1] < tol) --k;
  return k;
}

double Value(const ObserverDesign& d, const std::string& name) {
  for (const auto& [n, v] : d.values)
    if (n == name) return v;
  ADD_FAILURE() << "design value '" << name << "' missing";
  return std::numeric_limits<double>::quiet_NaN();
}

std::unique_ptr<Observer> Make(const std::string& name) {
  return test::BuildRegistry().CreateWithDefaults<Observer>(name);
}

std::unique_ptr<Observer> MakeWith(const std::string& name, const std::map<std::string, std::string>& kv) {
  const std::map<std::string, RawValue> raw = test::RawOptions(kv);
  const auto& d = test::BuildRegistry().Descriptor(PluginCategory::kObserver, name);
  return test::BuildRegistry().Create<Observer>(name, ParseOptions(d.options, raw, "observer.options"));
}

// ---- Â of eqs. (obsv:A_hat)–(obsv:alpha_hat), written out again from the paper --------------------

struct RefAHat {
  Eigen::Matrix2d A;
  double r1, r2;  // docs/paper-notes.md#observer-alpha-hat: r1 = −1 + σ̂f + α̂σ̂o + ¼σ̄cx‖U_o − L_oC‖ − ¼σ̂fσ̄cx‖U_o − L_oC‖,
                  // r2 = ¼σ̂fσ̄cx‖·‖ − 1
};

RefAHat ReferenceAHat(const LstmModel& m, const Eigen::MatrixXd& gain) {
  const int n = m.nx();
  const LstmCertificate c = Certify(m);
  auto sig = [](double v) { return 1.0 / (1.0 + std::exp(-v)); };
  auto norm2 = [](const Eigen::MatrixXd& M) { return Eigen::JacobiSVD<Eigen::MatrixXd>(M).singularValues()[0]; };
  double s_hat[3], nM[3];
  for (int g = 0; g < 3; ++g) {
    const Eigen::MatrixXd LC = gain.middleRows(g * n, n) * m.C;
    const Eigen::MatrixXd M = m.U.middleRows(g * n, n) - LC;
    Eigen::MatrixXd cat(n, m.nu() + n + 1 + n);  // [W_g u_max, U_g − L_g C, b_g, L_g C], u_max = 1
    cat << m.W.middleRows(g * n, n), M, m.b.segment(g * n, n), LC;
    s_hat[g] = sig(cat.cwiseAbs().rowwise().sum().maxCoeff());  // ∞-norm, docs/paper-notes.md#sigma-bar-norms
    nM[g] = norm2(M);                                           // 2-norm, docs/paper-notes.md#sigma-bar-norms
  }
  const LstmBounds& b = c.bounds;
  const double alpha = 0.25 * nM[0] * b.sigma_g_i * b.sigma_c_c / (1.0 - b.sigma_g_f) + b.sigma_g_i * b.norm_U_c +
                       0.25 * nM[1] * b.sigma_c_c;
  const double d = 0.25 * c.sigma_c_x * nM[2];
  RefAHat r;
  r.A << s_hat[0], alpha, s_hat[0] * s_hat[2], d + s_hat[2] * alpha;
  r.r1 = -1.0 + s_hat[0] + alpha * s_hat[2] + d - 0.25 * s_hat[0] * c.sigma_c_x * nM[2];
  r.r2 = 0.25 * s_hat[0] * c.sigma_c_x * nM[2] - 1.0;
  return r;
}

double Sigmoid(double v) { return 1.0 / (1.0 + std::exp(-v)); }

double Norm2(const Eigen::Matrix2d& A) { return Eigen::JacobiSVD<Eigen::Matrix2d>(A).singularValues()[0]; }

// ---- the seam ------------------------------------------------------------------------------------

/// A test observer: open loop, or a NaN estimate on request.
class ProbeObserver final : public Observer {
 public:
  bool produce_nan = false;
  int resets = 0;

 private:
  ObserverResult DoInitialize(const RecurrentModel&, ObserverDesign* design) override {
    design->description = "probe";
    return {};
  }
  void DoReset(const Eigen::VectorXd&) override { ++resets; }
  ObserverResult DoUpdate(const Eigen::VectorXd& u, const Eigen::VectorXd&, const Eigen::VectorXd&,
                          Eigen::VectorXd* chi) override {
    model().Step(*chi, u, *chi);
    if (produce_nan) (*chi)[0] = std::numeric_limits<double>::quiet_NaN();
    return {};
  }
};

TEST(ObserverSeam, StatusNames) {
  EXPECT_STREQ(ToString(ObserverStatus::kOk), "ok");
  EXPECT_STREQ(ToString(ObserverStatus::kInvalidInput), "invalid_input");
  EXPECT_STREQ(ToString(ObserverStatus::kNotApplicable), "not_applicable");
  EXPECT_STREQ(ToString(ObserverStatus::kDesignFailed), "design_failed");
  EXPECT_STREQ(ToString(ObserverStatus::kNumericalFailure), "numerical_failure");
}

TEST(ObserverSeam, UpdateAndResetBeforeInitializeAreRefused) {
  ProbeObserver obs;
  const ObserverResult r = obs.Update(Eigen::VectorXd::Zero(1), Eigen::VectorXd::Zero(1));
  EXPECT_EQ(r.status, ObserverStatus::kInvalidInput);
  EXPECT_TRUE(Contains(r.message, "Update() before Initialize()"));
  const ObserverResult s = obs.Reset(Eigen::VectorXd::Zero(14));
  EXPECT_EQ(s.status, ObserverStatus::kInvalidInput);
  EXPECT_TRUE(Contains(s.message, "Reset() before Initialize()"));
  EXPECT_FALSE(obs.initialized());
}

TEST(ObserverSeam, InitializeValidatesModelAndInitialState) {
  const LstmModel m = Fixture();
  ProbeObserver obs;
  ObserverResult r = obs.Initialize(*test::AsModel(m), Eigen::VectorXd::Zero(13));
  EXPECT_EQ(r.status, ObserverStatus::kInvalidInput);
  EXPECT_TRUE(Contains(r.message, "chi0 has 13 entries")) << r.message;
  EXPECT_TRUE(Contains(r.message, "has 14 (χ = [x; ξ], 2 n_x with n_x = 7)")) << r.message;
  Eigen::VectorXd nan0 = Eigen::VectorXd::Zero(14);
  nan0[3] = std::numeric_limits<double>::quiet_NaN();
  r = obs.Initialize(*test::AsModel(m), nan0);
  EXPECT_EQ(r.status, ObserverStatus::kInvalidInput);
  EXPECT_TRUE(Contains(r.message, "not finite"));
  r = obs.Initialize(*test::BuildRegistry().CreateWithDefaults<RecurrentModel>("lstm"), Eigen::VectorXd());
  EXPECT_EQ(r.status, ObserverStatus::kInvalidInput);
  EXPECT_TRUE(Contains(r.message, "n_x = 0"));
  LstmModel bad = m;
  bad.U(2, 3) = std::numeric_limits<double>::infinity();
  r = obs.Initialize(*test::AsModel(bad), Eigen::VectorXd::Zero(14));
  EXPECT_EQ(r.status, ObserverStatus::kInvalidInput);
  EXPECT_TRUE(Contains(r.message, "non-finite"));
  // (A weight block of the wrong shape cannot reach the seam any more: the model plugin reads and
  // checks the weights, RecurrentModel::LoadWeights.)
  EXPECT_FALSE(obs.initialized());
}

TEST(ObserverSeam, OutputIsCXiPlusBy) {
  const LstmModel m = Fixture();
  ProbeObserver obs;
  const Eigen::VectorXd chi0 = RandomState(7, 3);
  ASSERT_TRUE(obs.Initialize(*test::AsModel(m), chi0).ok());
  EXPECT_EQ(obs.resets, 1);  // DoReset after Initialize
  EXPECT_NEAR(obs.output()[0], (m.C * chi0.tail(7) + m.b_y)[0], 1e-15);
  ASSERT_TRUE(obs.Update(Eigen::VectorXd::Constant(1, 0.3), Eigen::VectorXd::Zero(1)).ok());
  Eigen::VectorXd expected(14);
  m.StepState(chi0, Eigen::VectorXd::Constant(1, 0.3), expected);
  EXPECT_EQ(obs.state(), expected);
  EXPECT_NEAR(obs.output()[0], (m.C * expected.tail(7) + m.b_y)[0], 1e-15);
  ASSERT_TRUE(obs.Reset(chi0).ok());
  EXPECT_EQ(obs.resets, 2);
  EXPECT_EQ(obs.state(), chi0);
  const ObserverResult bad = obs.Reset(Eigen::VectorXd::Zero(3));
  EXPECT_EQ(bad.status, ObserverStatus::kInvalidInput);
  EXPECT_TRUE(Contains(bad.message, "14 entries"));
}

TEST(ObserverSeam, NonFiniteUpdateKeepsTheEstimate) {
  const LstmModel m = Fixture();
  ProbeObserver obs;
  ASSERT_TRUE(obs.Initialize(*test::AsModel(m), RandomState(7, 4)).ok());
  const Eigen::VectorXd before = obs.state(), y_before = obs.output();
  obs.produce_nan = true;
  const ObserverResult r = obs.Update(Eigen::VectorXd::Zero(1), Eigen::VectorXd::Zero(1));
  EXPECT_EQ(r.status, ObserverStatus::kNumericalFailure);
  EXPECT_TRUE(Contains(r.message, "previous estimate is kept"));
  EXPECT_EQ(obs.state(), before);
  EXPECT_EQ(obs.output(), y_before);
}

// ---- every observer plugin ------------------------------------------------------------------------

TEST(Observers, LoadByNameFromTheRegistry) {
  for (const std::string& name : kObservers) {
    ASSERT_TRUE(test::BuildRegistry().Has(PluginCategory::kObserver, name)) << name;
    std::unique_ptr<Observer> obs = Make(name);
    ASSERT_NE(obs, nullptr) << name;
    EXPECT_FALSE(obs->initialized());
    const ObserverResult r = obs->Initialize(*test::AsModel(Fixture()), Eigen::VectorXd::Zero(14));
    ASSERT_TRUE(r.ok()) << name << ": " << r.message;
    EXPECT_FALSE(obs->design().description.empty()) << name;
    std::printf("[ design ] %-13s %s (%.3g ms)\n", name.c_str(), obs->design().description.c_str(),
                1e3 * Value(obs->design(), "design_time_s"));
  }
}

TEST(Observers, BadInputsAreRefusedAndLeaveTheEstimateUnchanged) {
  for (const std::string& name : kObservers) {
    std::unique_ptr<Observer> obs = Make(name);
    ASSERT_TRUE(obs->Initialize(*test::AsModel(Fixture()), RandomState(7, 5)).ok()) << name;
    ASSERT_TRUE(obs->Update(Eigen::VectorXd::Constant(1, 0.2), Eigen::VectorXd::Constant(1, 0.1)).ok());
    const Eigen::VectorXd before = obs->state(), y_before = obs->output();
    const double nan = std::numeric_limits<double>::quiet_NaN();
    struct Case {
      Eigen::VectorXd u, y;
      const char* message;
    };
    const std::vector<Case> cases = {
        {Eigen::VectorXd::Zero(2), Eigen::VectorXd::Zero(1), "the input u has 2 entries, the model takes n_u = 1"},
        {Eigen::VectorXd::Zero(1), Eigen::VectorXd::Zero(3), "the measurement y has 3 entries, the model has n_y = 1"},
        {Eigen::VectorXd::Zero(1), Eigen::VectorXd::Constant(1, nan), "the measurement y is not finite"},
        {Eigen::VectorXd::Constant(1, nan), Eigen::VectorXd::Zero(1), "the input u is not finite"},
        {Eigen::VectorXd::Zero(1), Eigen::VectorXd::Constant(1, std::numeric_limits<double>::infinity()),
         "the measurement y is not finite"},
    };
    for (const Case& c : cases) {
      const ObserverResult r = obs->Update(c.u, c.y);
      EXPECT_EQ(r.status, ObserverStatus::kInvalidInput) << name;
      EXPECT_TRUE(Contains(r.message, c.message)) << name;
      EXPECT_EQ(obs->state(), before) << name;
      EXPECT_EQ(obs->output(), y_before) << name;
    }
    // Still usable afterwards.
    EXPECT_TRUE(obs->Update(Eigen::VectorXd::Constant(1, 0.2), Eigen::VectorXd::Constant(1, 0.1)).ok()) << name;
  }
}

struct Case {
  std::string label;
  LstmModel m;
};

/// The fixture, three random single-output δISS networks and one with n_y = n_x = 3.
std::vector<Case> Cases() {
  std::vector<Case> cases = {{"fixture nx7", Fixture()}};
  for (std::uint64_t seed : {1u, 2u, 3u}) {
    const int nx = 2 + static_cast<int>(seed);
    cases.push_back({"random nx" + std::to_string(nx) + " seed " + std::to_string(seed), RandomDeltaIss(nx, seed)});
  }
  cases.push_back({"random nx3 ny3 seed 1", RandomDeltaIss(3, 1, 3)});
  return cases;
}

// Thm 3 (and the EKF in practice): with the LSTM as the plant, the estimate from a wrong initial state
// converges. Plant from a state it reaches from 0; observer from a random wrong state in (−0.9, 0.9);
// seeded piecewise-constant inputs in [−1, 1].
TEST(Observers, EstimationErrorVanishesWithTheLstmAsPlant) {
  const std::vector<Case> cases = Cases();
  const int T = 400;
  for (std::size_t i = 0; i < cases.size(); ++i) {
    const LstmModel& m = cases[i].m;
    const Eigen::MatrixXd u = PiecewiseConstant(T, 1, 100 + i);
    const Eigen::VectorXd chi_true = ReachedState(m, 300 + i);
    const Eigen::VectorXd chi_hat0 = RandomState(m.nx(), 200 + i);
    for (const std::string& name : kObservers) {
      std::unique_ptr<Observer> obs = Make(name);
      const std::vector<double> err = EstimationError(obs.get(), m, u, chi_true, chi_hat0);
      ASSERT_EQ(static_cast<int>(err.size()), T + 1);
      EXPECT_LT(err.back(), 1e-6) << name << " on " << cases[i].label;
      EXPECT_GT(err.front(), 0.5) << "the initial estimate must be wrong";
      std::printf("[ converge ] %-22s %-13s |e(0)| = %.3f  |e(10)| = %.2e  |e(30)| = %.2e  steps to 1e-6: %d\n",
                  cases[i].label.c_str(), name.c_str(), err[0], err[10], err[30], StepsToReach(err, 1e-6));
    }
  }
}

// ---- lstm_observer ------------------------------------------------------------------------------

TEST(LstmObserver, TunedGainsSatisfyProp3OnTheFixture) {
  const LstmModel m = Fixture();
  const LstmCertificate c = Certify(m);
  std::unique_ptr<Observer> obs = Make("lstm_observer");
  const ObserverResult r = obs->Initialize(*test::AsModel(m), Eigen::VectorXd::Zero(14));
  ASSERT_TRUE(r.ok()) << r.message;
  const ObserverDesign& d = obs->design();
  ASSERT_EQ(d.gain.rows(), 21);
  ASSERT_EQ(d.gain.cols(), 1);
  EXPECT_EQ(Value(d, "fallback"), 0.0) << d.description;
  const RefAHat ref = ReferenceAHat(m, d.gain);
  // The plugin's Â is the paper's.
  EXPECT_NEAR(Value(d, "norm_A_hat"), Norm2(ref.A), 1e-12);
  EXPECT_NEAR(Value(d, "rho_A_hat"), SpectralRadius2(ref.A), 1e-12);
  EXPECT_NEAR(Value(d, "jury_r1_hat"), ref.r1, 1e-12);
  EXPECT_NEAR(Value(d, "jury_r2_hat"), ref.r2, 1e-12);
  // Thm 3 and docs/paper-notes.md#observer-alpha-hat, with the design margin kept.
  EXPECT_LT(SpectralRadius2(ref.A), 1.0);
  EXPECT_LE(ref.r1, -Value(d, "margin") + 1e-12);
  EXPECT_LE(ref.r2, -Value(d, "margin") + 1e-12);
  // The tuning improves on L = 0 (Â(0) = A_δ, ‖A_δ‖ and ρ(A_δ) = 0.95 from the certificate).
  EXPECT_NEAR(Value(d, "norm_A_delta"), Norm2(c.A_delta), 1e-12);
  EXPECT_NEAR(Value(d, "rho_A_delta"), c.rho_A_delta, 1e-15);
  EXPECT_LT(Value(d, "norm_A_hat"), Value(d, "norm_A_delta"));
  std::printf(
      "[ Prop. 3 ] fixture: ||A_hat|| = %.6f vs ||A_delta|| = %.6f; rho(A_hat) = %.6f vs rho(A_delta) = %.6f; "
      "%g evaluations; |L|_max = %.3g\n",
      Value(d, "norm_A_hat"), Value(d, "norm_A_delta"), Value(d, "rho_A_hat"), Value(d, "rho_A_delta"),
      Value(d, "nlopt_evaluations"), d.gain.cwiseAbs().maxCoeff());
  std::printf("[ Prop. 3 ] A_hat = [[%.6f, %.6f], [%.6f, %.6f]], A_delta = [[%.6f, %.6f], [%.6f, %.6f]]\n", ref.A(0, 0),
              ref.A(0, 1), ref.A(1, 0), ref.A(1, 1), c.A_delta(0, 0), c.A_delta(0, 1), c.A_delta(1, 0),
              c.A_delta(1, 1));
}

// With L = 0 the design problem is the certificate: Â(0) = A_δ (docs/paper-notes.md#observer-alpha-hat). One evaluation
// (L = 0 only) makes the plugin report exactly that, and fall back to L = 0 with the reason.
TEST(LstmObserver, ZeroGainGivesADeltaAndFallbackSaysWhy) {
  const LstmModel m = Fixture();
  const LstmCertificate c = Certify(m);
  std::unique_ptr<Observer> obs = MakeWith("lstm_observer", {{"max_evaluations", "1"}});
  ASSERT_TRUE(obs->Initialize(*test::AsModel(m), Eigen::VectorXd::Zero(14)).ok());
  const ObserverDesign& d = obs->design();
  EXPECT_EQ(Value(d, "fallback"), 1.0);
  EXPECT_TRUE(Contains(d.description, "L = 0 (fallback: no gain improved")) << d.description;
  EXPECT_EQ(d.gain, Eigen::MatrixXd::Zero(21, 1));
  EXPECT_NEAR(Value(d, "rho_A_hat"), c.rho_A_delta, 1e-15);
  EXPECT_NEAR(Value(d, "jury_r1_hat"), c.r1, 1e-15);
  EXPECT_NEAR(Value(d, "jury_r2_hat"), c.r2, 1e-15);
  EXPECT_NEAR(Value(d, "rho_A_delta"), 0.95, 0.005);  // the fixture's certificate (tests/fixtures/README.md)
  // The reference formula agrees at L = 0 too.
  EXPECT_LT((ReferenceAHat(m, d.gain).A - c.A_delta).cwiseAbs().maxCoeff(), 1e-12);
}

TEST(LstmObserver, RefusesAModelThatIsNotDeltaIss) {
  const LstmModel m = LstmModel::Random(4, 1, 1, 9, 2.0);
  ASSERT_FALSE(Certify(m).delta_iss);
  std::unique_ptr<Observer> obs = Make("lstm_observer");
  const ObserverResult r = obs->Initialize(*test::AsModel(m), Eigen::VectorXd::Zero(8));
  EXPECT_EQ(r.status, ObserverStatus::kNotApplicable);
  EXPECT_TRUE(Contains(r.message, "the model is not delta-ISS")) << r.message;
  EXPECT_TRUE(Contains(r.message, "Thm 3")) << r.message;
  EXPECT_FALSE(obs->initialized());
}

/// ‖A‖₂ of Thm 1's matrix A: a lower bound of ‖Â(L)‖ for every L, since Â ≥ A entrywise (σ̂_g ≥ σ̄_g by
/// the triangle inequality on the rows of [W_g, U_g − L_gC, b_g, L_gC]; α̂ ≥ σ̄_g^i‖U_c‖; ¼σ̄_c^x‖U_o − L_oC‖ ≥ 0)
/// and the 2-norm of a nonnegative matrix grows with its entries.
double LowerBound(const LstmModel& m) { return Norm2(Certify(m).A); }

// Each algorithm and start on the fixture and on random δISS networks: the result always satisfies
// the theory (checked independently) and respects the lower bound; the printed table is the
// measurement behind the defaults.
TEST(LstmObserver, EveryAlgorithmGivesACertifiedGain) {
  const std::vector<Case> cases = Cases();
  for (const char* algorithm : {"LN_COBYLA", "AUGLAG_LN_SBPLX", "AUGLAG_LN_NELDERMEAD"}) {
    for (const char* start : {"zero", "cancellation"}) {
      for (const Case& c : cases) {
        std::unique_ptr<Observer> obs = MakeWith("lstm_observer", {{"algorithm", algorithm}, {"warm_start", start}});
        ASSERT_TRUE(obs->Initialize(*test::AsModel(c.m), Eigen::VectorXd::Zero(2 * c.m.nx())).ok());
        const ObserverDesign& d = obs->design();
        const RefAHat ref = ReferenceAHat(c.m, d.gain);
        const std::string where = std::string(algorithm) + " " + start + " " + c.label;
        EXPECT_LT(SpectralRadius2(ref.A), 1.0) << where;
        EXPECT_LT(ref.r1, 0.0) << where;
        EXPECT_LT(ref.r2, 0.0) << where;
        EXPECT_LE(Norm2(ref.A), Value(d, "norm_A_delta") + 1e-15) << where;
        EXPECT_GE(Norm2(ref.A), LowerBound(c.m) - 1e-12) << where;
        std::printf(
            "[ algorithm ] %-20s %-12s %-21s ||A_hat|| = %.6f (L = 0: %.6f, bound %.6f) rho %.6f (%.6f) "
            "evals %4g %5.1f ms\n",
            algorithm, start, c.label.c_str(), Value(d, "norm_A_hat"), Value(d, "norm_A_delta"), LowerBound(c.m),
            Value(d, "rho_A_hat"), Value(d, "rho_A_delta"), Value(d, "nlopt_evaluations"),
            1e3 * Value(d, "design_time_s"));
      }
    }
  }
}

// With n_y = n_x and C invertible the optimum of Prop. 3 is known: L_g = U_g C⁻¹ gives U_g − L_gC = 0
// and leaves every ∞-norm row unchanged, so Â = A (Thm 1's matrix), the lower bound above.
TEST(LstmObserver, ReachesTheKnownOptimumWhenCIsInvertible) {
  const LstmModel m = RandomDeltaIss(3, 1, 3);
  ASSERT_GT(Eigen::JacobiSVD<Eigen::MatrixXd>(m.C).singularValues()[2], 1e-3);  // C invertible
  std::unique_ptr<Observer> obs = MakeWith("lstm_observer", {{"warm_start", "cancellation"}});
  ASSERT_TRUE(obs->Initialize(*test::AsModel(m), Eigen::VectorXd::Zero(6)).ok());
  const ObserverDesign& d = obs->design();
  const LstmCertificate c = Certify(m);
  EXPECT_NEAR(Value(d, "norm_A_hat"), Norm2(c.A), 1e-12);
  EXPECT_NEAR(Value(d, "rho_A_hat"), c.rho_A, 1e-12);
  Eigen::MatrixXd expected(9, 3);
  for (int g = 0; g < 3; ++g) expected.middleRows(3 * g, 3) = m.U.middleRows(3 * g, 3) * m.C.inverse();
  EXPECT_LT((d.gain - expected).cwiseAbs().maxCoeff(), 1e-9);
  std::printf("[ optimum ] nx3 ny3: ||A_hat|| = %.6f = ||A|| (L = 0: %.6f), rho(A_hat) = %.6f (rho(A_delta) = %.6f)\n",
              Value(d, "norm_A_hat"), Value(d, "norm_A_delta"), Value(d, "rho_A_hat"), Value(d, "rho_A_delta"));
}

// Eq. (eq:e_chi), the heart of Thm 3: along any trajectory of the plant (inside its invariant set,
// |u| ≤ 1) the error norms obey [‖e_x⁺‖; ‖e_ξ⁺‖] ≤ Â [‖e_x‖; ‖e_ξ‖] componentwise, with Â of the tuned
// gains (lstm_observer) and Â = A_δ for L = 0 (open_loop, Thm 2).
TEST(LstmObserver, ErrorNormsObeyTheAHatBoundAtEveryStep) {
  for (const Case& c : Cases()) {
    const LstmModel& m = c.m;
    const int n = m.nx();
    for (const std::string& name : {std::string("lstm_observer"), std::string("open_loop")}) {
      std::unique_ptr<Observer> obs = Make(name);
      ASSERT_TRUE(obs->Initialize(*test::AsModel(m), RandomState(n, 41)).ok());
      const Eigen::Matrix2d A = ReferenceAHat(m, obs->design().gain).A;
      if (name == "open_loop") {
        EXPECT_LT((A - Certify(m).A_delta).cwiseAbs().maxCoeff(), 1e-12);
      }
      const Eigen::MatrixXd u = PiecewiseConstant(60, 1, 43);
      Eigen::VectorXd chi = ReachedState(m, 42), y(m.ny());
      double tightest = 0.0;  // largest actual / bound over the run (≤ 1 by Thm 3)
      for (int k = 0; k < u.rows(); ++k) {
        const Eigen::Vector2d e((chi.head(n) - obs->state().head(n)).norm(),
                                (chi.tail(n) - obs->state().tail(n)).norm());
        m.Output(chi.tail(n), y);
        ASSERT_TRUE(obs->Update(u.row(k).transpose(), y).ok());
        m.StepState(chi, u.row(k).transpose(), chi);
        const Eigen::Vector2d e_next((chi.head(n) - obs->state().head(n)).norm(),
                                     (chi.tail(n) - obs->state().tail(n)).norm());
        const Eigen::Vector2d bound = A * e;
        if (bound.minCoeff() < 1e-12) break;  // converged to rounding level
        for (int r = 0; r < 2; ++r) {
          EXPECT_LE(e_next[r], bound[r] * (1 + 1e-12)) << name << " on " << c.label << " at k = " << k;
          tightest = std::max(tightest, e_next[r] / bound[r]);
        }
      }
      std::printf("[ bound ] %-22s %-13s actual / bound at most %.3f\n", c.label.c_str(), name.c_str(), tightest);
    }
  }
}

// Speed: Thm 3 guarantees the error contracts at least as fast as ρ(Â)^k, so a tuned observer has a
// better guaranteed rate than the open loop (ρ(A_δ)^k). The actual errors on the same case are
// printed (steps to reach 1e-6, error after 10 and 30 steps): on these networks they are the same as the
// open loop's (the forget gate and U_c set the rate; see FasterThanOpenLoopWhenTheOutputGateLoopDominates
// and DISABLED_SpeedSurvey below for where and why the gains do make the error decay faster).
TEST(LstmObserver, GuaranteedRateBeatsOpenLoopAndActualSpeedIsMeasured) {
  const std::vector<Case> cases = Cases();
  for (std::size_t i = 0; i < cases.size(); ++i) {
    const LstmModel& m = cases[i].m;
    const Eigen::MatrixXd u = PiecewiseConstant(400, 1, 500 + i);
    const Eigen::VectorXd chi_true = ReachedState(m, 600 + i), chi_hat0 = RandomState(m.nx(), 700 + i);
    for (const char* start : {"zero", "cancellation"}) {
      std::unique_ptr<Observer> tuned = MakeWith("lstm_observer", {{"warm_start", start}});
      std::unique_ptr<Observer> open = Make("open_loop");
      const std::vector<double> e_t = EstimationError(tuned.get(), m, u, chi_true, chi_hat0);
      const std::vector<double> e_o = EstimationError(open.get(), m, u, chi_true, chi_hat0);
      const double rho_hat = Value(tuned->design(), "rho_A_hat"), rho_delta = Value(tuned->design(), "rho_A_delta");
      EXPECT_LT(rho_hat, rho_delta) << cases[i].label << " " << start;
      std::printf(
          "[ speed ] %-22s %-12s rho %.4f vs %.4f | steps to 1e-6 %3d vs %3d | e(10) %.3e vs %.3e | "
          "e(30) %.3e vs %.3e  (tuned vs open loop)\n",
          cases[i].label.c_str(), start, rho_hat, rho_delta, StepsToReach(e_t, 1e-6), StepsToReach(e_o, 1e-6), e_t[10],
          e_o[10], e_t[30], e_o[30]);
    }
  }
}

// ---- actual speed: when is the tuned observer faster than the open loop? --------------------------
//
// The gains enter only the gates, so with L_gC = U_g the gates see the true ξ and the linearised error map
// loses its gate paths e_ξ → σ_g'(z_g)·{x, σ_c(z_c), σ_c(x⁺)}·U_g; the forget-gate self-loop σ_g(z_f) ∘ e_x and
// the candidate path through U_c stay (see the header of plugins/observer/lstm_observer/lstm_observer.cpp).
// The tests below measure where that matters.

/// Errors ‖χ(k) − χ̂(k)‖₂, k = 0..T, of an initialised observer restarted at chi_hat0 (no redesign).
std::vector<double> ErrorsFrom(Observer* obs, const LstmModel& m, const Eigen::MatrixXd& u,
                               const Eigen::VectorXd& chi_true0, const Eigen::VectorXd& chi_hat0) {
  EXPECT_TRUE(obs->Reset(chi_hat0).ok());
  Eigen::VectorXd chi = chi_true0, y(m.ny()), uk(m.nu());
  std::vector<double> err;
  for (int k = 0; k < u.rows(); ++k) {
    err.push_back((chi - obs->state()).norm());
    m.Output(chi.tail(m.nx()), y);
    uk = u.row(k).transpose();
    EXPECT_TRUE(obs->Update(uk, y).ok());
    m.StepState(chi, uk, chi);
  }
  err.push_back((chi - obs->state()).norm());
  return err;
}

double Median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  const std::size_t n = v.size();
  return n == 0 ? std::numeric_limits<double>::quiet_NaN() : (n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]));
}

/// Tuned vs open loop over many trials: steps to 1e-6 and the error ratios after 10 and 30 steps.
struct SpeedSummary {
  int trials = 0, faster = 0, slower = 0;
  std::vector<double> steps_ratio, e10_ratio, e30_ratio, steps_tuned, steps_open;
  void Add(const std::vector<double>& et, const std::vector<double>& eo) {
    const int st = StepsToReach(et, 1e-6), so = StepsToReach(eo, 1e-6);
    ++trials;
    faster += st < so;
    slower += st > so;
    steps_tuned.push_back(st);
    steps_open.push_back(so);
    steps_ratio.push_back(static_cast<double>(st) / std::max(so, 1));
    e10_ratio.push_back(et[10] / std::max(eo[10], 1e-300));
    e30_ratio.push_back(et[30] / std::max(eo[30], 1e-300));
  }
  void Print(const std::string& label) const {
    std::printf(
        "[ speed ] %-40s %3d trials: tuned faster %5.1f %%, slower %5.1f %% | steps to 1e-6 median %4.1f vs %4.1f, "
        "ratio median %.3f | e(10) ratio median %.3g | e(30) ratio median %.3g\n",
        label.c_str(), trials, 100.0 * faster / trials, 100.0 * slower / trials, Median(steps_tuned),
        Median(steps_open), Median(steps_ratio), Median(e10_ratio), Median(e30_ratio));
  }
};

/// A wrong initial estimate: each entry of chi_true moved by up to ±scale (seeded), kept in (−1, 1).
Eigen::VectorXd Perturbed(const Eigen::VectorXd& chi_true, double scale, std::uint64_t seed) {
  Rng rng(seed, 29);
  Eigen::VectorXd chi = chi_true;
  for (Eigen::Index j = 0; j < chi.size(); ++j)
    chi[j] = std::clamp(chi[j] + scale * rng.Uniform(-1.0, 1.0), -0.99, 0.99);
  return chi;
}

/// lstm_observer (with `options`) vs open_loop on m: n_inputs seeded 300-step inputs, each with initial
/// errors of four sizes (±0.01, ±0.1, ±0.5, ±2 per entry, clamped), the plant from a reached state.
void Survey(const LstmModel& m, const std::map<std::string, std::string>& options, int n_inputs, std::uint64_t seed,
            SpeedSummary* s) {
  std::unique_ptr<Observer> tuned = MakeWith("lstm_observer", options);
  std::unique_ptr<Observer> open = Make("open_loop");
  const Eigen::VectorXd zero = Eigen::VectorXd::Zero(m.state_dim());
  ASSERT_TRUE(tuned->Initialize(*test::AsModel(m), zero).ok());
  ASSERT_TRUE(open->Initialize(*test::AsModel(m), zero).ok());
  for (int r = 0; r < n_inputs; ++r) {
    const Eigen::MatrixXd u = PiecewiseConstant(300, m.nu(), seed * 1000 + r);
    const Eigen::VectorXd chi_true = ReachedState(m, seed * 1000 + 500 + r);
    int q = 0;
    for (double scale : {0.01, 0.1, 0.5, 2.0}) {
      const Eigen::VectorXd chi_hat0 = Perturbed(chi_true, scale, seed * 1000 + 100 * q++ + r);
      s->Add(ErrorsFrom(tuned.get(), m, u, chi_true, chi_hat0), ErrorsFrom(open.get(), m, u, chi_true, chi_hat0));
    }
  }
}

/// Spectral radius of the observer's error map linearised at χ̂ = χ* (central differences of Update()
/// with y = C ξ* + b_y and u fixed): the asymptotic rate of its estimation error near that operating point.
double LinearisedErrorRate(Observer* obs, const LstmModel& m, const Eigen::VectorXd& chi_star,
                           const Eigen::VectorXd& u) {
  const int n2 = m.state_dim();
  Eigen::VectorXd y(m.ny());
  m.Output(chi_star.tail(m.nx()), y);
  Eigen::MatrixXd J(n2, n2);
  const double h = 1e-6;
  for (int j = 0; j < n2; ++j) {
    Eigen::VectorXd plus = chi_star, minus = chi_star;
    plus[j] += h;
    minus[j] -= h;
    EXPECT_TRUE(obs->Reset(plus).ok());
    EXPECT_TRUE(obs->Update(u, y).ok());
    const Eigen::VectorXd a = obs->state();
    EXPECT_TRUE(obs->Reset(minus).ok());
    EXPECT_TRUE(obs->Update(u, y).ok());
    J.col(j) = (a - obs->state()) / (2 * h);
  }
  return J.eigenvalues().cwiseAbs().maxCoeff();
}

/// χ* for u = 0 (300 steps from 0; a δISS network forgets its initial state).
Eigen::VectorXd RestState(const LstmModel& m) {
  Eigen::VectorXd chi = Eigen::VectorXd::Zero(m.state_dim());
  for (int k = 0; k < 300; ++k) m.StepState(chi, Eigen::VectorXd::Zero(m.nu()), chi);
  return chi;
}

/// An "output-gate loop" network, built so that the gate path the gains can cancel sets the open loop's rate:
///  - forget gate σ(b_f) = σ(−beta), input gate open (b_i = 2), candidate of fixed sign per unit (|b_c| in
///    [1, 2]), W in ±0.1, U_f, U_i, U_c in ±1e-3: the paths L cannot touch are slow only
///    through σ(b_f);
///  - U_o = s P with P seen through the measurement (n_y = n_x: P = I, C = I + U(±0.3); n_y = 1: P ∝ k cᵀ with
///    C = cᵀ), s = `fraction` of the largest s keeping r1, r2 < −0.02 (Prop. 2): the δISS bound allows
///    ¼σ̄_c^x‖U_o‖ close to 1;
///  - centred: b_o = −U_o ξ* with ξ* = ½σ_c(x*) the operating point, so σ_g'(z_o) ≈ ¼ (its maximum) there;
///  - coherent (n_y = 1): sign(k_j) = sign(ξ*_j), c_j > 0, so the loop gain cᵀ diag(σ_g' σ_c(x*)) k adds up
///    instead of cancelling.
LstmModel OutputGateLoop(int nx, int ny, std::uint64_t seed, double beta, double fraction, bool centred = true,
                         bool coherent = true) {
  Rng rng(seed, 37);
  LstmModel m(nx, 1, ny);
  m.W.setZero();
  m.U.setZero();
  m.b.setZero();
  m.b_y.setZero();
  for (int j = 0; j < nx; ++j) {
    for (int g = 0; g < 4; ++g) m.W(g * nx + j, 0) = rng.Uniform(-0.1, 0.1);
    for (int g : {kGateF, kGateI, kGateC})
      for (int l = 0; l < nx; ++l) m.U(g * nx + j, l) = rng.Uniform(-1e-3, 1e-3);
  }
  m.bg(kGateF).setConstant(-beta);
  m.bg(kGateI).setConstant(2.0);
  Eigen::VectorXd xi_star(nx);
  for (int j = 0; j < nx; ++j) {
    const double bc = (rng.Uniform() < 0.5 ? -1.0 : 1.0) * rng.Uniform(1.0, 2.0);
    m.bg(kGateC)[j] = bc;
    const double x_star = Sigmoid(2.0) * std::tanh(bc) / (1.0 - Sigmoid(-beta));  // x* = i σ_c(b_c) / (1 − f)
    xi_star[j] = 0.5 * std::tanh(x_star);                                         // ξ* = o σ_c(x*), o = ½
  }
  Eigen::MatrixXd P(nx, nx);
  if (ny == nx) {
    m.C = Eigen::MatrixXd::Identity(nx, nx);
    for (int j = 0; j < nx; ++j)
      for (int l = 0; l < nx; ++l) m.C(j, l) += rng.Uniform(-0.3, 0.3);
    P = Eigen::MatrixXd::Identity(nx, nx);
  } else {
    Eigen::VectorXd k(nx);
    for (int j = 0; j < nx; ++j) {
      m.C(0, j) = rng.Uniform(0.3, 1.0) * (coherent ? 1.0 : (xi_star[j] > 0 ? 1.0 : -1.0));
      k[j] = rng.Uniform(0.3, 1.0) * (xi_star[j] > 0 ? 1.0 : -1.0);
    }
    P = k * m.C;
    P /= Eigen::JacobiSVD<Eigen::MatrixXd>(P).singularValues()[0];
  }
  auto set = [&](double s) {
    m.Ug(kGateO) = s * P;
    m.bg(kGateO) = centred ? Eigen::VectorXd(-s * P * xi_star) : Eigen::VectorXd::Zero(nx);
  };
  double lo = 0, hi = 16;
  for (int it = 0; it < 40; ++it) {
    const double s = 0.5 * (lo + hi);
    set(s);
    const LstmCertificate c = Certify(m);
    (c.r1 < -0.02 && c.r2 < -0.02 ? lo : hi) = s;
  }
  set(fraction * lo);
  EXPECT_TRUE(Certify(m).delta_iss);
  return m;
}

// The class where the paper's observer is reliably faster, and by how much, from the linearisation: for
// output-gate-loop networks (OutputGateLoop, beta = 0, 0.9 of the δISS limit) the tuned gains cancel U_o, so
// the tuned error map's rate is the forget gate's, σ(b_f) = ½, while the open loop keeps the loop
// σ_g'(z_o)σ_c(x*)U_o. Then steps to 1e-6 scale as ln(1e-6/e0)/ln ρ, i.e. tuned/open ≈ ln ρ_open / ln ρ_tuned.
// Asserted: the certified rate improves; the linearised tuned rate is ½ (±0.01) and below the open loop's;
// every trial (5 inputs × 4 initial-error sizes per network) converges in fewer steps; the median step ratio
// is at most 1.5 × the linearised prediction (the excess is the transient far from χ*, measured ≤ 1.35 ×).
TEST(LstmObserver, FasterThanOpenLoopWhenTheOutputGateLoopDominates) {
  for (const bool single_output : {false, true}) {
    std::vector<double> pooled;  // tuned / open-loop steps to 1e-6, every trial of the class
    for (std::uint64_t seed = 1; seed <= 4; ++seed) {
      const int nx = 3 + static_cast<int>(seed % 3);
      const LstmModel m = OutputGateLoop(nx, single_output ? 1 : nx, seed, 0.0, 0.9);
      std::unique_ptr<Observer> tuned = Make("lstm_observer");  // default options
      std::unique_ptr<Observer> open = Make("open_loop");
      ASSERT_TRUE(tuned->Initialize(*test::AsModel(m), Eigen::VectorXd::Zero(2 * nx)).ok());
      ASSERT_TRUE(open->Initialize(*test::AsModel(m), Eigen::VectorXd::Zero(2 * nx)).ok());
      const std::string where =
          "n_x " + std::to_string(nx) + (single_output ? " n_y 1" : " n_y n_x") + " seed " + std::to_string(seed);
      EXPECT_LT(Value(tuned->design(), "rho_A_hat"), Value(tuned->design(), "rho_A_delta")) << where;
      const Eigen::VectorXd chi_star = RestState(m), u0 = Eigen::VectorXd::Zero(1);
      const double rate_tuned = LinearisedErrorRate(tuned.get(), m, chi_star, u0);
      const double rate_open = LinearisedErrorRate(open.get(), m, chi_star, u0);
      EXPECT_NEAR(rate_tuned, 0.5, 0.01) << where;  // σ(b_f) = σ(0)
      EXPECT_LT(rate_tuned, rate_open) << where;
      const double predicted = std::log(rate_open) / std::log(rate_tuned);
      SpeedSummary s;
      Survey(m, {}, 5, seed, &s);
      EXPECT_EQ(s.faster, s.trials) << where;
      EXPECT_LE(Median(s.steps_ratio), 1.5 * predicted) << where;
      pooled.insert(pooled.end(), s.steps_ratio.begin(), s.steps_ratio.end());
      char label[120];
      std::snprintf(label, sizeof label, "loop %s: rate %.3f vs %.3f, predicted %.3f", where.c_str(), rate_tuned,
                    rate_open, predicted);
      s.Print(label);
    }
    std::printf("[ speed ] loop %s: median steps ratio over %zu trials %.3f\n", single_output ? "n_y 1" : "n_y n_x",
                pooled.size(), Median(pooled));
  }
}

// The measurement behind the finding (prints; run with --gtest_also_run_disabled_tests, ~15 s): the tuned
// observer (both starts) against the open loop on random δISS networks, on the fixture, and on the output-gate
// loop with and without the two properties the theory says it needs (centred output gate, coherent signs).
TEST(LstmObserver, DISABLED_SpeedSurvey) {
  for (const char* start : {"zero", "cancellation"}) {
    const std::map<std::string, std::string> options = {{"warm_start", start}};
    SpeedSummary fixture, random1, randomn;
    Survey(Fixture(), options, 20, 1, &fixture);
    for (std::uint64_t seed = 1; seed <= 20; ++seed) {
      Survey(RandomDeltaIss(3 + static_cast<int>(seed % 5), seed), options, 5, seed, &random1);
      const int nx = 3 + static_cast<int>(seed % 3);
      Survey(RandomDeltaIss(nx, seed, nx), options, 5, seed, &randomn);
    }
    fixture.Print(std::string("fixture, ") + start);
    random1.Print(std::string("random n_y = 1, ") + start);
    randomn.Print(std::string("random n_y = n_x, ") + start);
    for (double beta : {0.0, 2.0}) {
      for (const bool single_output : {false, true}) {
        for (int variant = 0; variant < (single_output ? 3 : 2); ++variant) {
          const bool centred = variant != 1, coherent = variant != 2;
          SpeedSummary s;
          for (std::uint64_t seed = 1; seed <= 10; ++seed) {
            const int nx = 3 + static_cast<int>(seed % 3);
            Survey(OutputGateLoop(nx, single_output ? 1 : nx, seed, beta, 0.9, centred, coherent), options, 5, seed,
                   &s);
          }
          char label[120];
          std::snprintf(label, sizeof label, "loop b_f=-%.0f %s%s%s, %s", beta, single_output ? "n_y=1" : "n_y=n_x",
                        centred ? "" : " uncentred", coherent ? "" : " incoherent", start);
          s.Print(label);
        }
      }
    }
  }
}

// Why random networks and the fixture show no speed-up (prints): the linearised error rates of the tuned
// (default) and open-loop observers at the rest state agree to ~3 digits and sit near the largest forget gate
// value — the path the gains cannot reach — while on the output-gate loop they differ.
TEST(LstmObserver, DISABLED_LinearisedRates) {
  std::vector<std::pair<std::string, LstmModel>> nets = {{"fixture", Fixture()}};
  for (std::uint64_t s = 1; s <= 4; ++s) {
    nets.push_back({"random n_y=1 seed " + std::to_string(s), RandomDeltaIss(3 + static_cast<int>(s % 5), s)});
    const int nx = 3 + static_cast<int>(s % 3);
    nets.push_back({"random n_y=n_x seed " + std::to_string(s), RandomDeltaIss(nx, s, nx)});
    nets.push_back({"loop n_y=1 seed " + std::to_string(s), OutputGateLoop(nx, 1, s, 0.0, 0.9)});
  }
  for (const auto& [label, m] : nets) {
    std::unique_ptr<Observer> tuned = Make("lstm_observer");
    std::unique_ptr<Observer> open = Make("open_loop");
    ASSERT_TRUE(tuned->Initialize(*test::AsModel(m), Eigen::VectorXd::Zero(m.state_dim())).ok());
    ASSERT_TRUE(open->Initialize(*test::AsModel(m), Eigen::VectorXd::Zero(m.state_dim())).ok());
    const Eigen::VectorXd chi = RestState(m), u0 = Eigen::VectorXd::Zero(m.nu());
    const Eigen::VectorXd zf = m.Wg(kGateF) * u0 + m.Ug(kGateF) * chi.tail(m.nx()) + m.bg(kGateF);
    double f_max = 0;
    for (int j = 0; j < m.nx(); ++j) f_max = std::max(f_max, Sigmoid(zf[j]));
    auto norm2 = [](const Eigen::MatrixXd& M) { return Eigen::JacobiSVD<Eigen::MatrixXd>(M).singularValues()[0]; };
    std::printf(
        "[ rates ] %-22s tuned %.4f open %.4f | max f %.4f | ||U_f|| %.3f ||U_i|| %.3f ||U_o|| %.3f ||U_c|| %.3f\n",
        label.c_str(), LinearisedErrorRate(tuned.get(), m, chi, u0), LinearisedErrorRate(open.get(), m, chi, u0), f_max,
        norm2(m.Ug(kGateF)), norm2(m.Ug(kGateI)), norm2(m.Ug(kGateO)), norm2(m.Ug(kGateC)));
  }
}

// warm_start = zero vs cancellation (prints; the measurement behind the default): ‖Â‖ reached as the fraction
// of the gap ‖A_δ‖ − ‖A‖ closed (‖A‖: the lower bound for every L), fallbacks and design time.
TEST(LstmObserver, DISABLED_WarmStartSurvey) {
  struct Family {
    const char* label;
    int count;
    std::function<LstmModel(std::uint64_t)> make;
  };
  const std::vector<Family> families = {
      {"fixture", 1, [](std::uint64_t) { return Fixture(); }},
      {"random n_y=1", 15, [](std::uint64_t s) { return RandomDeltaIss(3 + static_cast<int>(s % 5), s); }},
      {"random n_y=n_x", 15,
       [](std::uint64_t s) { return RandomDeltaIss(3 + static_cast<int>(s % 3), s, 3 + static_cast<int>(s % 3)); }},
      {"random n_y=2", 15, [](std::uint64_t s) { return RandomDeltaIss(3 + static_cast<int>(s % 3), s, 2); }},
      {"loop n_y=1", 15, [](std::uint64_t s) { return OutputGateLoop(3 + static_cast<int>(s % 3), 1, s, 0.0, 0.9); }},
      {"loop n_y=n_x", 15,
       [](std::uint64_t s) {
         return OutputGateLoop(3 + static_cast<int>(s % 3), 3 + static_cast<int>(s % 3), s, 0.0, 0.9);
       }},
  };
  for (const Family& f : families) {
    int better = 0, worse = 0, fallback_zero = 0, fallback_cancellation = 0;
    double worst = 0.0;  // largest (‖Â‖_cancellation − ‖Â‖_zero) / ‖Â‖_zero
    std::vector<double> gap_zero, gap_cancellation, ms_zero, ms_cancellation;
    for (std::uint64_t seed = 1; seed <= static_cast<std::uint64_t>(f.count); ++seed) {
      const LstmModel m = f.make(seed);
      double norm[2], ms[2], fallback[2];
      int q = 0;
      for (const char* start : {"zero", "cancellation"}) {
        std::unique_ptr<Observer> obs = MakeWith("lstm_observer", {{"warm_start", start}});
        ASSERT_TRUE(obs->Initialize(*test::AsModel(m), Eigen::VectorXd::Zero(2 * m.nx())).ok());
        norm[q] = Value(obs->design(), "norm_A_hat");
        ms[q] = 1e3 * Value(obs->design(), "design_time_s");
        fallback[q++] = Value(obs->design(), "fallback");
      }
      const double nd = Norm2(Certify(m).A_delta), lb = LowerBound(m);
      gap_zero.push_back((nd - norm[0]) / (nd - lb));
      gap_cancellation.push_back((nd - norm[1]) / (nd - lb));
      ms_zero.push_back(ms[0]);
      ms_cancellation.push_back(ms[1]);
      better += norm[1] < norm[0] - 1e-9;
      worse += norm[1] > norm[0] + 1e-9;
      worst = std::max(worst, (norm[1] - norm[0]) / norm[0]);
      fallback_zero += fallback[0] > 0;
      fallback_cancellation += fallback[1] > 0;
    }
    std::printf(
        "[ warm start ] %-15s %2d networks: gap closed median zero %.3f, cancellation %.3f (min %.3f / %.3f); "
        "cancellation better %d, worse %d (by at most %.2g relative); fallbacks %d / %d; median %.1f / %.1f ms\n",
        f.label, f.count, Median(gap_zero), Median(gap_cancellation),
        *std::min_element(gap_zero.begin(), gap_zero.end()),
        *std::min_element(gap_cancellation.begin(), gap_cancellation.end()), better, worse, worst, fallback_zero,
        fallback_cancellation, Median(ms_zero), Median(ms_cancellation));
  }
}

// ---- allocation ----------------------------------------------------------------------------------

using test::CountAllocations;

TEST(Observers, UpdateDoesNotAllocate) {
#ifndef ISSMPC_MALLOC_COUNTER
  GTEST_SKIP() << "malloc counting is off under sanitizers";
#else
  const LstmModel m = Fixture();
  const Eigen::VectorXd u = Eigen::VectorXd::Constant(1, 0.2), y = Eigen::VectorXd::Constant(1, 0.1);
  // LstmModel::StepJacobians (framework/src/lstm.cpp), which the EKF must call, allocates work vectors of
  // its own; the EKF is allowed exactly those and nothing more.
  Eigen::VectorXd chi = Eigen::VectorXd::Zero(14), next(14);
  Eigen::MatrixXd F(14, 14), G(14, 1);
  const long step_jacobians = CountAllocations([&] { m.StepJacobians(chi, u, next, F, G); });
  for (const std::string& name : kObservers) {
    std::unique_ptr<Observer> obs = Make(name);
    ASSERT_TRUE(obs->Initialize(*test::AsModel(m), RandomState(7, 8)).ok());
    // The mhe's window (M = 10 by default) grows for its first updates, and its solver sizes its work
    // arrays for each new size: warm up until the window is full and has slid.
    const int warm_up = name == "mhe" ? 12 : 1;
    for (int k = 0; k < warm_up; ++k) ASSERT_TRUE(obs->Update(u, y).ok()) << name;
    bool ok = true;
    const long n = CountAllocations([&] {
      for (int k = 0; k < 10; ++k) ok = obs->Update(u, y).ok() && ok;
    });
    EXPECT_TRUE(ok);
    EXPECT_EQ(n, name == "ekf" ? 10 * step_jacobians : 0) << name;
    std::printf("[ alloc ] %-13s %ld mallocs in 10 updates (StepJacobians: %ld per call)\n", name.c_str(), n,
                step_jacobians);
  }
#endif
}

// ---- ekf ------------------------------------------------------------------------------------------

TEST(Ekf, DiagonalOptionsMustMatchTheModel) {
  std::unique_ptr<Observer> obs = MakeWith("ekf", {{"process_noise_variance", "[1e-6, 1e-6, 1e-6]"}});
  const ObserverResult r = obs->Initialize(*test::AsModel(Fixture()), Eigen::VectorXd::Zero(14));
  EXPECT_EQ(r.status, ObserverStatus::kInvalidInput);
  EXPECT_TRUE(Contains(r.message, "process_noise_variance has 3 values; give 1")) << r.message;
  EXPECT_TRUE(Contains(r.message, "or 14 (one per state")) << r.message;
  EXPECT_FALSE(obs->initialized());
  std::unique_ptr<Observer> ok = MakeWith("ekf", {{"measurement_noise_variance", "[2e-4]"}});
  EXPECT_TRUE(ok->Initialize(*test::AsModel(Fixture()), Eigen::VectorXd::Zero(14)).ok());
}

}  // namespace
}  // namespace issmpc
