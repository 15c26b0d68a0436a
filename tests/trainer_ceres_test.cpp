// Tests of the trainer/ceres plugin (plugins/trainer/ceres): Levenberg–Marquardt on the free-run
// residuals (optionally after an L-BFGS warm start) and L-BFGS on the full loss of Section
// "Identification" (docs/paper-notes.md#loss-sign). The "plant" is a known δISS LSTM with n_x = 3, forced by
// piecewise-constant random inputs, with a little output noise; everything is seeded.
#include <gtest/gtest.h>

#include <cmath>
#include <map>
#include <stdexcept>
#include <memory>
#include <string>
#include <vector>

#include "issmpc/certificate.h"
#include "issmpc/certificate_bounds.h"
#include "issmpc/dataset.h"
#include "issmpc/error.h"
#include "issmpc/lstm.h"
#include "issmpc/options.h"
#include "issmpc/rng.h"
#include "issmpc/trainer.h"
#include "support/teacher_lstm.h"
#include "support/trainer_fixture.h"
#include "test_util.h"

namespace issmpc {
namespace {

constexpr int kNx = 3;
constexpr int kSamples = 300;
constexpr double kNoiseStd = 1e-3;  // output noise (plant output spans about ±0.1)

// The teacher LSTM's data set (tests/support/teacher_lstm.h) with a little output noise.
Dataset MakeDataset(int samples) {
  test::TeacherRecipe recipe = test::TeacherRecipe::Of(kNx, samples);
  recipe.noise_std = kNoiseStd;
  return test::TeacherDataset(recipe);
}
const Dataset& SyntheticDataset() {
  static const Dataset ds = MakeDataset(kSamples);
  return ds;
}

TrainingOptions BaseOptions() { return test::TeacherTrainingOptions(kNx); }

const PluginDescriptor& Descriptor() { return test::BuildRegistry().Descriptor(PluginCategory::kTrainer, "ceres"); }

using test::KeyValues;

Options ParseKeys(const KeyValues& kv) { return test::ParseTrainerKeys("ceres", kv); }

TrainingResult RunTrainer(const Dataset& ds, const TrainingOptions& topt, const KeyValues& kv) {
  return test::RunTrainer("ceres", ds, topt, kv);
}
TrainingResult RunTrainer(const TrainingOptions& topt, const KeyValues& kv) {
  return RunTrainer(SyntheticDataset(), topt, kv);
}

using test::ExpectConsistent;

// The ways of running the plugin: pure LM (epigraph penalty), LM with the direct surrogate penalty,
// LM after an L-BFGS warm start, L-BFGS.
const KeyValues kPureLm = {{"method", "lm"}, {"lbfgs_warm_start_iterations", "0"}};
const KeyValues kDirectLm = {{"method", "lm"}, {"lbfgs_warm_start_iterations", "0"}, {"delta_iss", "penalty"}};
const KeyValues kWarmLm = {{"method", "lm"}, {"lbfgs_warm_start_iterations", "20"}};
const KeyValues kLbfgs = {{"method", "lbfgs"}, {"smoothing", "0"}};
// L-BFGS on the smoothed penalty with continuation (smoothing > 0).
const KeyValues kSmoothLbfgs = {{"method", "lbfgs"}, {"smoothing", "0.01"}, {"smoothing_stages", "2"}};

TEST(TrainerCeres, IsRegisteredWithDocumentedOptions) {
  const PluginDescriptor& d = Descriptor();
  const std::map<std::string, const OptionSpec*> by_name = test::DocumentedOptions(d);
  for (const char* name :
       {"method", "delta_iss", "linear_solver", "penalty_weight", "function_tolerance", "gradient_tolerance",
        "parameter_tolerance", "initial_trust_region_radius", "lbfgs_rank", "lbfgs_warm_start_iterations",
        "freeze_below", "early_stopping_patience", "smoothing", "smoothing_reduction", "smoothing_stages"}) {
    EXPECT_TRUE(by_name.count(name)) << name;
  }
  const Options defaults = Options::Defaults(d.options);
  EXPECT_EQ(defaults.GetString("method"), "lbfgs");  // measured best on the paper's data (ceres_trainer.cpp)
  EXPECT_EQ(defaults.GetString("delta_iss"), "lifted");
  EXPECT_GT(defaults.GetDouble("penalty_weight"), 0.0);
  // The surrogate penalty is documented where users look for it.
  EXPECT_NE(by_name.at("delta_iss")->doc.find("max(r_j + clearance, 0)"), std::string::npos);
}

std::string MethodName(const ::testing::TestParamInfo<KeyValues>& info) {
  const KeyValues& kv = info.param;
  if (kv.at("method") == "lbfgs") return kv.at("smoothing") == "0" ? "Lbfgs" : "SmoothLbfgs";
  if (kv.count("delta_iss")) return "DirectLm";
  return kv.at("lbfgs_warm_start_iterations") == "0" ? "Lm" : "WarmLm";
}

// Every way of running the plugin.
class TrainerCeresMethod : public ::testing::TestWithParam<KeyValues> {};
// The ways that fit (the direct penalty does not: DirectPenaltyStallsWhereTheLiftedOneDoesNot).
class TrainerCeresFit : public ::testing::TestWithParam<KeyValues> {};

TEST_P(TrainerCeresFit, ReducesTheLossAndKeepsTheNetworkDeltaIss) {
  const TrainingOptions topt = BaseOptions();
  const TrainingProblem problem(SyntheticDataset(), topt, test::BuildRegistry());
  const std::unique_ptr<RecurrentModel> initial = problem.InitialModel(topt.seed);  // what restart 0 starts from
  const double loss0 = problem.Loss(*initial, nullptr);
  const double val0 = problem.ValidationMse(*initial);

  const TrainingResult r = RunTrainer(topt, GetParam());
  ExpectConsistent(r);
  ASSERT_TRUE(r.usable()) << r.message;
  EXPECT_TRUE(r.status == TrainingStatus::kConverged || r.status == TrainingStatus::kIterationLimit)
      << ToString(r.status) << ": " << r.message;
  EXPECT_NE(r.message.find("Ceres"), std::string::npos) << r.message;  // Ceres' BriefReport
  // One log entry per Ceres iteration, numbered from 0 (the initial network) without gaps.
  ASSERT_GE(r.log.size(), 2u);
  for (std::size_t i = 0; i < r.log.size(); ++i) EXPECT_EQ(r.log[i].iteration, static_cast<int>(i));
  EXPECT_EQ(r.log.front().loss, loss0);
  EXPECT_LE(r.iterations, topt.max_iterations + 1);
  // Decreasing-ish: far below the start, and never far above the best so far.
  EXPECT_LT(r.log.back().loss, 0.05 * loss0) << "initial loss " << loss0;
  double best = INFINITY;
  for (const TrainingIteration& it : r.log) {
    EXPECT_LT(it.loss, 1.5 * std::min(best, loss0)) << "iteration " << it.iteration;
    best = std::min(best, it.loss);
  }
  EXPECT_LT(r.best_validation_mse, 0.05 * val0) << "initial validation MSE " << val0;
  EXPECT_GT(problem.ValidationFit(*r.model), 80.0);
  // The penalty keeps the kept network δISS-certified (docs/paper-notes.md#loss-sign).
  const LstmCertificate c = Certify(test::LstmOf(*r.model), 1.0);
  EXPECT_TRUE(c.delta_iss) << "r1 = " << c.r1 << ", r2 = " << c.r2;
}

TEST_P(TrainerCeresMethod, SameSeedGivesIdenticalWeightsForAnyThreadCount) {
  TrainingOptions topt = BaseOptions();
  topt.max_iterations = 25;
  const TrainingResult a = RunTrainer(topt, GetParam());
  const TrainingResult b = RunTrainer(topt, GetParam());
  ASSERT_TRUE(a.usable() && b.usable()) << a.message;
  test::ExpectIdenticalRuns(a, b);  // bit-identical
  TrainingOptions two_jobs = topt;
  two_jobs.jobs = 2;
  const TrainingResult c = RunTrainer(two_jobs, GetParam());
  EXPECT_EQ(test::Params(*c.model), test::Params(*a.model));
  ASSERT_EQ(c.log.size(), a.log.size());
  for (std::size_t i = 0; i < a.log.size(); ++i) EXPECT_EQ(c.log[i].loss, a.log[i].loss) << i;
  TrainingOptions other = topt;
  other.seed = 4;
  EXPECT_NE(test::Params(*RunTrainer(other, GetParam()).model), test::Params(*a.model));
}

TEST_P(TrainerCeresMethod, MaxIterationsGivesIterationLimit) {
  TrainingOptions topt = BaseOptions();
  topt.max_iterations = 4;
  topt.restarts = 2;
  KeyValues kv = GetParam();
  if (kv.at("method") == "lm" && kv.at("lbfgs_warm_start_iterations") != "0") kv["lbfgs_warm_start_iterations"] = "2";
  const TrainingResult r = RunTrainer(topt, kv);
  ExpectConsistent(r);
  ASSERT_TRUE(r.usable()) << r.message;
  EXPECT_EQ(r.status, TrainingStatus::kIterationLimit) << r.message;
  ASSERT_EQ(r.iterations, 10);  // iterations 0..4 of each restart
  for (int i = 0; i < 10; ++i) {
    EXPECT_EQ(r.log[i].restart, i / 5);
    EXPECT_EQ(r.log[i].iteration, i % 5);
  }
  EXPECT_TRUE(r.best_restart == 0 || r.best_restart == 1);
  EXPECT_NE(r.message.find("restart 1"), std::string::npos) << r.message;
}

TEST_P(TrainerCeresMethod, WallClockBudgetGivesTimeLimit) {
  // n_x = 7 (260 weights), 3 × 2000 samples and no convergence tests: far from converged after 0.3 s.
  static const Dataset long_data = MakeDataset(2000);
  TrainingOptions topt = BaseOptions();
  topt.nx = 7;
  topt.max_iterations = 1000000;
  topt.max_wall_time_s = 0.3;
  KeyValues kv = GetParam();
  kv["function_tolerance"] = "0";
  kv["gradient_tolerance"] = "0";
  kv["parameter_tolerance"] = "0";
  const TrainingResult r = RunTrainer(long_data, topt, kv);
  test::ExpectStoppedByWallClock(r, 0.3, 5.0);
}

TEST_P(TrainerCeresMethod, EarlyStoppingTriggersWhenValidationStopsImproving) {
  TrainingOptions topt = BaseOptions();
  topt.max_iterations = 2000;
  const int patience = 3;
  KeyValues kv = GetParam();
  kv["early_stopping_patience"] = std::to_string(patience);
  kv["function_tolerance"] = "0";
  kv["gradient_tolerance"] = "0";
  kv["parameter_tolerance"] = "0";
  const TrainingResult r = RunTrainer(topt, kv);
  ExpectConsistent(r);
  ASSERT_TRUE(r.usable()) << r.message;
  EXPECT_EQ(r.status, TrainingStatus::kEarlyStopped) << r.message;
  EXPECT_NE(r.message.find("did not improve"), std::string::npos) << r.message;
  // The last `patience` iterations did not beat the best one before them.
  test::ExpectStoppedAfterNoImprovement(r, patience);
}

TEST_P(TrainerCeresMethod, OverflowingDataNeverGivesANonFiniteUsableModel) {
  // Finite data whose normalised output (~1e160) overflows the squared error: the loss is +inf
  // from the first evaluation on.
  Dataset ds = SyntheticDataset();
  ds.normalization.y_min = Eigen::VectorXd::Constant(1, 0.0);
  ds.normalization.y_max = Eigen::VectorXd::Constant(1, 1e-160);
  const TrainingResult r = RunTrainer(ds, BaseOptions(), GetParam());
  ExpectConsistent(r);
  EXPECT_FALSE(r.usable());
  EXPECT_EQ(r.status, TrainingStatus::kFailed) << r.message;
  EXPECT_NE(r.message.find("non_finite_loss"), std::string::npos) << r.message;
  for (const TrainingIteration& it : r.log) EXPECT_FALSE(std::isfinite(it.loss));
}

INSTANTIATE_TEST_SUITE_P(Methods, TrainerCeresMethod,
                         ::testing::Values(kPureLm, kDirectLm, kWarmLm, kLbfgs, kSmoothLbfgs), MethodName);
INSTANTIATE_TEST_SUITE_P(Methods, TrainerCeresFit, ::testing::Values(kPureLm, kWarmLm, kLbfgs, kSmoothLbfgs),
                         MethodName);

TEST(TrainerCeres, DirectPenaltyStallsWhereTheLiftedOneDoesNot) {
  // Why delta_iss = lifted is the default: the same LM from the same start, with the δISS penalty as
  // two residuals on r1, r2 (non-smooth maxima inside) and in epigraph form.
  const TrainingOptions topt = BaseOptions();
  const TrainingProblem problem(SyntheticDataset(), topt, test::BuildRegistry());
  const double loss0 = problem.Loss(*problem.InitialModel(topt.seed), nullptr);
  const TrainingResult direct = RunTrainer(topt, kDirectLm);
  const TrainingResult lifted = RunTrainer(topt, kPureLm);
  ASSERT_TRUE(direct.usable() && lifted.usable()) << direct.message << lifted.message;
  EXPECT_LT(direct.log.back().loss, loss0);
  EXPECT_TRUE(Certify(test::LstmOf(*direct.model), 1.0).delta_iss);
  EXPECT_LT(lifted.log.back().loss, 0.1 * direct.log.back().loss);
}

TEST(TrainerCeres, DenseQrAndNormalCholeskyAgree) {
  TrainingOptions topt = BaseOptions();
  topt.max_iterations = 15;
  KeyValues qr = kPureLm, chol = kPureLm;
  qr["linear_solver"] = "dense_qr";
  chol["linear_solver"] = "dense_normal_cholesky";
  const TrainingResult a = RunTrainer(topt, qr);
  const TrainingResult b = RunTrainer(topt, chol);
  ASSERT_TRUE(a.usable() && b.usable());
  EXPECT_NEAR(a.log.back().loss, b.log.back().loss, 1e-3 * a.log.front().loss);
}

TEST(TrainerCeres, InvalidOptionsAreRejectedWithAMessage) {
  test::ExpectRejected("ceres", {
                                    {"method", "newton", "method"},
                                    {"method", "LM", "method"},
                                    {"linear_solver", "sparse_schur", "linear_solver"},
                                    {"penalty_weight", "0", "penalty_weight"},
                                    {"penalty_weight", "-1", "penalty_weight"},
                                    {"penalty_weight", "heavy", "penalty_weight"},
                                    {"function_tolerance", "-1e-6", "function_tolerance"},
                                    {"gradient_tolerance", "2", "gradient_tolerance"},
                                    {"parameter_tolerance", "-1", "parameter_tolerance"},
                                    {"initial_trust_region_radius", "0", "initial_trust_region_radius"},
                                    {"lbfgs_rank", "0", "lbfgs_rank"},
                                    {"lbfgs_rank", "2.5", "lbfgs_rank"},
                                    {"lbfgs_warm_start_iterations", "-1", "lbfgs_warm_start_iterations"},
                                    {"delta_iss", "barrier", "delta_iss"},
                                    {"freeze_below", "-1e-3", "freeze_below"},
                                    {"early_stopping_patience", "-2", "early_stopping_patience"},
                                    {"smoothing", "-1e-3", "smoothing"},
                                    {"smoothing", "2", "smoothing"},
                                    {"smoothing_reduction", "0", "smoothing_reduction"},
                                    {"smoothing_reduction", "1.5", "smoothing_reduction"},
                                    {"smoothing_stages", "0", "smoothing_stages"},
                                    {"linear_solvr", "dense_qr", "linear_solver"},
                                });
  EXPECT_NO_THROW(ParseKeys({{"method", "lbfgs"},
                             {"linear_solver", "dense_qr"},
                             {"penalty_weight", "10"},
                             {"function_tolerance", "1e-8"},
                             {"gradient_tolerance", "0"},
                             {"parameter_tolerance", "1e-10"},
                             {"initial_trust_region_radius", "1"},
                             {"lbfgs_rank", "5"},
                             {"lbfgs_warm_start_iterations", "100"},
                             {"delta_iss", "penalty"},
                             {"freeze_below", "0"},
                             {"early_stopping_patience", "10"}}));
}

TEST(TrainerCeres, ResidualsFromBoundsMatchTheCertificateAndAreMonotone) {
  // The test vector of docs/paper-notes.md#test-vector, then random bounds.
  LstmBounds b;
  b.sigma_g_f = 0.82, b.sigma_g_i = 0.51, b.sigma_g_o = 0.61, b.sigma_c_c = 0.93;
  b.norm_U_f = b.norm_U_i = b.norm_U_o = 0.01, b.norm_U_c = 0.4;
  Rng rng(7, 0);
  for (int trial = 0; trial < 20; ++trial) {
    if (trial > 0) {
      b.sigma_g_f = rng.Uniform(0.5, 0.95), b.sigma_g_i = rng.Uniform(0.5, 0.95), b.sigma_g_o = rng.Uniform(0.5, 0.95);
      b.sigma_c_c = rng.Uniform(0.0, 0.99);
      b.norm_U_f = rng.Uniform(0, 1), b.norm_U_i = rng.Uniform(0, 1), b.norm_U_o = rng.Uniform(0, 1);
      b.norm_U_c = rng.Uniform(0, 1);
    }
    const double x[8] = {b.sigma_g_f, b.sigma_g_i, b.sigma_g_o, b.sigma_c_c,
                         b.norm_U_f,  b.norm_U_i,  b.norm_U_o,  b.norm_U_c};
    double r1 = 0, r2 = 0;
    Eigen::Matrix<double, 2, 8> d;
    DeltaIssResidualsFromBounds(x, &r1, &r2, &d);
    const LstmCertificate c = CertifyBounds(b, 1.0);
    EXPECT_NEAR(r1, c.r1, 1e-14);
    EXPECT_NEAR(r2, c.r2, 1e-14);
    for (int k = 0; k < 8; ++k) {
      double xp[8], xm[8];
      std::copy(x, x + 8, xp);
      std::copy(x, x + 8, xm);
      const double h = 1e-6;
      xp[k] += h;
      xm[k] -= h;
      double p1, p2, m1, m2;
      DeltaIssResidualsFromBounds(xp, &p1, &p2, nullptr);
      DeltaIssResidualsFromBounds(xm, &m1, &m2, nullptr);
      EXPECT_NEAR(d(0, k), (p1 - m1) / (2 * h), 1e-7) << k;
      EXPECT_NEAR(d(1, k), (p2 - m2) / (2 * h), 1e-7) << k;
      // Nondecreasing in every bound: what makes the epigraph (lifted) penalty certify.
      EXPECT_GE(d(0, k), 0.0) << k;
      EXPECT_GE(d(1, k), 0.0) << k;
    }
  }
}

// Networks for the smooth-bound tests: random, shrunk towards the certified region, with the
// features where the exact r1, r2 have kinks: U_f, U_i, U_o exactly zero (|a| and ‖U‖ at 0, as
// certified training ends), two tied rows of the f gate, and a repeated top singular value of U_c.
std::vector<LstmModel> KinkyNetworks() {
  std::vector<LstmModel> out;
  for (std::uint64_t seed = 1; seed <= 4; ++seed) {
    LstmModel m = LstmModel::Random(7, 1, 1, seed, 0.4);
    if (seed >= 2) {
      m.Ug(kGateF).setZero();
      m.Ug(kGateI).setZero();
      m.Ug(kGateO).setZero();
    }
    if (seed >= 3) {
      m.Wg(kGateF).row(1) = m.Wg(kGateF).row(0);
      m.bg(kGateF)[1] = m.bg(kGateF)[0];
    }
    if (seed == 4) m.Ug(kGateC) = 0.3 * Eigen::MatrixXd::Identity(7, 7);
    out.push_back(m);
  }
  return out;
}

TEST(SmoothDeltaIss, IsAnUpperBoundThatConvergesToTheExactResiduals) {
  // certificate.h: r̃_j ≥ r_j for every δ > 0 (so r̃ < 0 certifies, Prop. 2), r̃ → r as δ → 0, and
  // δ = 0 is exactly DeltaIssResidualGradients.
  for (const LstmModel& m : KinkyNetworks()) {
    double r1 = 0, r2 = 0;
    Eigen::VectorXd g1, g2, h1, h2;
    DeltaIssResidualGradients(m, 1.0, &r1, &r2, &g1, &g2);
    double z1 = 0, z2 = 0;
    SmoothDeltaIssResidualGradients(m, 1.0, 0.0, &z1, &z2, &h1, &h2);
    EXPECT_EQ(z1, r1);
    EXPECT_EQ(z2, r2);
    EXPECT_EQ((g1 - h1).norm(), 0.0);
    double prev_gap = INFINITY;
    for (double delta : {1e-1, 1e-2, 1e-3, 1e-4}) {
      double s1 = 0, s2 = 0;
      SmoothDeltaIssResidualGradients(m, 1.0, delta, &s1, &s2, nullptr, nullptr);
      EXPECT_GE(s1, r1) << "delta " << delta;
      EXPECT_GE(s2, r2) << "delta " << delta;
      const double gap = std::max(s1 - r1, s2 - r2);
      // Each bound moves by O(δ) (at most 9δ in a row sum of 9 entries, δ·log 7 from the row maximum,
      // δ·√(1 + log 7) in a norm) and r1, r2 have slopes of order 1 in them.
      EXPECT_LT(gap, 20 * delta) << "delta " << delta;
      EXPECT_LT(gap, prev_gap);
      prev_gap = gap;
    }
  }
}

TEST(SmoothDeltaIss, GradientMatchesFiniteDifferences) {
  // The gradient is exact (no finite differences in the library); here it is checked against central
  // differences, also at U_f = U_i = U_o = 0 and at ties, where the exact r has only subgradients.
  for (const LstmModel& m0 : KinkyNetworks()) {
    for (double delta : {1e-1, 1e-2}) {
      double r1 = 0, r2 = 0;
      Eigen::VectorXd g1, g2;
      SmoothDeltaIssResidualGradients(m0, 1.0, delta, &r1, &r2, &g1, &g2);
      const Eigen::VectorXd theta = m0.params();
      LstmModel m = m0;
      double worst = 0;
      for (int k = 0; k < m.offset_C(); ++k) {
        const double h = 1e-6 * delta;
        Eigen::VectorXd t = theta;
        t[k] += h;
        m.SetParams(t.data());
        double p1, p2, q1, q2;
        SmoothDeltaIssResidualGradients(m, 1.0, delta, &p1, &p2, nullptr, nullptr);
        t[k] -= 2 * h;
        m.SetParams(t.data());
        SmoothDeltaIssResidualGradients(m, 1.0, delta, &q1, &q2, nullptr, nullptr);
        worst = std::max(worst, std::abs(g1[k] - (p1 - q1) / (2 * h)));
        worst = std::max(worst, std::abs(g2[k] - (p2 - q2) / (2 * h)));
      }
      EXPECT_LT(worst, 1e-5) << "delta " << delta;
      // The output layer does not enter the certificate.
      EXPECT_EQ(g1.tail(m.num_params() - m.offset_C()).norm(), 0.0);
    }
  }
  double r1, r2;
  EXPECT_THROW(SmoothDeltaIssResidualGradients(KinkyNetworks()[0], 1.0, -1e-3, &r1, &r2, nullptr, nullptr),
               std::invalid_argument);
}

TEST(SmoothDeltaIss, SmoothedLossBoundsTheLossAndHasItsGradient) {
  TrainingOptions topt = BaseOptions();
  const TrainingProblem problem(SyntheticDataset(), topt, test::BuildRegistry());
  const std::unique_ptr<RecurrentModel> initial = problem.InitialModel(topt.seed);
  const RecurrentModel& m = *initial;
  const LstmModel lstm = test::LstmOf(m);
  TrainingProblem::LossParts exact, parts;
  const double loss = problem.Loss(m, nullptr, &exact);
  EXPECT_EQ(problem.SmoothedLoss(m, 0.0, nullptr, &parts), loss);
  for (double delta : {1e-2, 1e-3}) {
    Eigen::VectorXd g;
    const double smooth = problem.SmoothedLoss(m, delta, &g, &parts);
    EXPECT_GE(smooth, loss);
    EXPECT_LT(smooth - loss, 2 * 20 * delta * (topt.rho_plus + topt.rho_minus) + 2 * delta * topt.rho_plus);
    // parts are the exact ones.
    EXPECT_EQ(parts.mse, exact.mse);
    EXPECT_EQ(parts.penalty, exact.penalty);
    EXPECT_EQ(parts.r1, exact.r1);
    EXPECT_EQ(parts.r2, exact.r2);
    const Eigen::VectorXd theta = test::Params(m);
    const std::unique_ptr<RecurrentModel> mm = m.Clone();
    for (int k : {0, lstm.offset_U() + 1, lstm.offset_b() + 2, lstm.offset_C()}) {
      const double h = 1e-6;
      Eigen::VectorXd t = theta;
      t[k] += h;
      mm->SetParams(t);
      const double p = problem.SmoothedLoss(*mm, delta, nullptr);
      t[k] -= 2 * h;
      mm->SetParams(t);
      const double q = problem.SmoothedLoss(*mm, delta, nullptr);
      EXPECT_NEAR(g[k], (p - q) / (2 * h), 1e-6 * (1 + std::abs(g[k]))) << "parameter " << k;
    }
  }
  EXPECT_THROW(problem.SmoothedLoss(m, -1.0, nullptr), std::invalid_argument);
  EXPECT_THROW(problem.SmoothedLoss(m, NAN, nullptr), std::invalid_argument);
}

}  // namespace
}  // namespace issmpc
