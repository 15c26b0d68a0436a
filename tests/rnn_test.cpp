// Tests of the `rnn` model class (plugins/model/rnn, docs/models.md#rnn), the Elman network
// x⁺ = tanh(W u + U x + b), y = C x + b_y: its mathematics directly (the static library issmpc_rnn:
// step, Jacobians and vector–Jacobian products against central differences and a reference written
// here; θ's layout; the weights object; the certificate on hand-made weights with known ‖U‖∞; the
// contraction it certifies and the invariant box; the smoothed residual as an upper bound with its
// gradient; the sequence evaluator's MSE gradient and residual Jacobian against central differences;
// the "does not allocate" claims), and the plugin through the model seam (model files, refusals with
// their messages, the training initialisation). All seeds are fixed.
//
// Finite-difference tolerances: a central difference with step h has truncation error ~h²·|f'''|/6
// and rounding error ~ε·|f|/h (ε = 2.2e-16). With h = 1e-6 on unit-scale quantities that is ~1e-12 +
// ~2e-10; the 1e-7 relative tolerances leave a margin of more than 100 over both, while a wrong term
// of a derivative (a missing tanh′, a transposed block) is off by order 1.
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <iterator>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

#include "issmpc/error.h"
#include "issmpc/model.h"
#include "issmpc/model_file.h"
#include "issmpc/model_weights.h"
#include "issmpc/rng.h"
#include "rnn_certificate.h"
#include "rnn_network.h"
#include "rnn_sequence.h"
#include "rnn_weights.h"
#include "support/malloc_counter.h"
#include "test_util.h"

namespace issmpc {
namespace {

using Eigen::MatrixXd;
using Eigen::VectorXd;
using issmpc_rnn::RnnNetwork;
using RowMajor = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

constexpr double kStep = 1e-6;
constexpr double kTolerance = 1e-7;

VectorXd RandomVec(Rng& rng, int n, double lo, double hi) {
  VectorXd v(n);
  for (int i = 0; i < n; ++i) v[i] = rng.Uniform(lo, hi);
  return v;
}
MatrixXd RandomMat(Rng& rng, int rows, int cols, double lo, double hi) {
  MatrixXd m(rows, cols);
  for (int j = 0; j < cols; ++j)
    for (int i = 0; i < rows; ++i) m(i, j) = rng.Uniform(lo, hi);
  return m;
}
/// max |a − b| / (1 + max |b|).
double RelativeError(const MatrixXd& a, const MatrixXd& b) {
  return (a - b).cwiseAbs().maxCoeff() / (1.0 + b.cwiseAbs().maxCoeff());
}
bool BitEqual(const MatrixXd& a, const MatrixXd& b) {
  return a.rows() == b.rows() && a.cols() == b.cols() && (a.array() == b.array()).all();
}
VectorXd Params(const RnnNetwork& n) {
  VectorXd theta(n.num_params());
  n.GetParams(theta.data());
  return theta;
}
/// docs/models.md#rnn as printed, with nothing shared with rnn_network.cpp.
VectorXd ReferenceStep(const RnnNetwork& n, const VectorXd& x, const VectorXd& u) {
  return (n.W * u + n.U * x + n.b).array().tanh().matrix();
}

/// A network with weights drawn wider than Random's (entries up to ±1.5, so tanh saturates somewhere).
RnnNetwork WideNetwork(int nx, int nu, int ny, std::uint64_t seed) {
  Rng rng(seed);
  RnnNetwork n(nx, nu, ny);
  n.W = RandomMat(rng, nx, nu, -1.5, 1.5);
  n.U = RandomMat(rng, nx, nx, -1.5, 1.5);
  n.b = RandomVec(rng, nx, -1.5, 1.5);
  n.C = RandomMat(rng, ny, nx, -1.5, 1.5);
  n.b_y = RandomVec(rng, ny, -1.5, 1.5);
  return n;
}

// ---- the network -----------------------------------------------------------------------------------

TEST(RnnNetwork, StepIsTheEquationAndMayWorkInPlace) {
  const RnnNetwork n = WideNetwork(5, 2, 2, 1);
  Rng rng(2);
  for (int trial = 0; trial < 5; ++trial) {
    const VectorXd x = RandomVec(rng, 5, -1, 1), u = RandomVec(rng, 2, -1, 1);
    VectorXd next(5);
    n.Step(x, u, next);
    EXPECT_LE((next - ReferenceStep(n, x, u)).cwiseAbs().maxCoeff(), 1e-15);
    VectorXd in_place = x;
    n.Step(in_place, u, in_place);
    EXPECT_TRUE(BitEqual(in_place, next));
    VectorXd y(2);
    n.Output(x, y);
    EXPECT_LE((y - (n.C * x + n.b_y)).cwiseAbs().maxCoeff(), 1e-15);
  }
}

TEST(RnnNetwork, StepJacobiansMatchCentralDifferences) {
  const RnnNetwork n = WideNetwork(5, 2, 2, 3);
  Rng rng(4);
  for (int trial = 0; trial < 5; ++trial) {
    const VectorXd x = RandomVec(rng, 5, -1, 1), u = RandomVec(rng, 2, -1, 1);
    VectorXd next(5), plus(5), minus(5);
    MatrixXd A(5, 5), B(5, 2), A_fd(5, 5), B_fd(5, 2);
    n.StepJacobians(x, u, next, A, B);
    VectorXd step_next(5);
    n.Step(x, u, step_next);
    EXPECT_TRUE(BitEqual(next, step_next)) << "StepJacobians' x⁺ is not Step's";
    for (int j = 0; j < 7; ++j) {
      VectorXd xp = x, xm = x, up = u, um = u;
      (j < 5 ? xp[j] : up[j - 5]) += kStep;
      (j < 5 ? xm[j] : um[j - 5]) -= kStep;
      n.Step(xp, up, plus);
      n.Step(xm, um, minus);
      (j < 5 ? A_fd.col(j) : B_fd.col(j - 5)) = (plus - minus) / (2 * kStep);
    }
    EXPECT_LE(RelativeError(A, A_fd), kTolerance);
    EXPECT_LE(RelativeError(B, B_fd), kTolerance);
    VectorXd in_place = x;
    MatrixXd A2(5, 5), B2(5, 2);
    n.StepJacobians(in_place, u, in_place, A2, B2);
    EXPECT_TRUE(BitEqual(in_place, next) && BitEqual(A2, A) && BitEqual(B2, B));
  }
}

TEST(RnnNetwork, StepVjpIsTheTransposedJacobianAndTheParameterGradient) {
  RnnNetwork n = WideNetwork(4, 2, 1, 5);
  Rng rng(6);
  const VectorXd x = RandomVec(rng, 4, -1, 1), u = RandomVec(rng, 2, -1, 1), lambda = RandomVec(rng, 4, -1, 1);
  VectorXd next(4), lambda_x(4), lambda_u(2), grad = VectorXd::Zero(n.offset_C());
  MatrixXd A(4, 4), B(4, 2);
  n.StepJacobians(x, u, next, A, B);
  n.StepVjp(x, u, lambda, grad, lambda_x, lambda_u);
  EXPECT_LE(RelativeError(lambda_x, A.transpose() * lambda), 1e-14);
  EXPECT_LE(RelativeError(lambda_u, B.transpose() * lambda), 1e-14);
  const VectorXd theta = Params(n);
  VectorXd fd(n.offset_C()), plus(4), minus(4);
  for (int k = 0; k < n.offset_C(); ++k) {  // ∂(λᵀ x⁺)/∂θ_k
    VectorXd tp = theta, tm = theta;
    tp[k] += kStep;
    tm[k] -= kStep;
    n.SetParams(tp.data());
    n.Step(x, u, plus);
    n.SetParams(tm.data());
    n.Step(x, u, minus);
    fd[k] = lambda.dot(plus - minus) / (2 * kStep);
  }
  n.SetParams(theta.data());
  EXPECT_LE(RelativeError(grad, fd), kTolerance);
}

TEST(RnnNetwork, ThetaLayoutIsWThenUThenBThenCThenBy) {
  // θ = [vec(W); vec(U); b; vec(C); b_y], column-major (docs/models.md#rnn), on weights written here.
  RnnNetwork n(2, 1, 1);
  n.W << 1, 2;
  n.U << 3, 4, 5, 6;  // rows (3, 4) and (5, 6): vec(U) = (3, 5, 4, 6)
  n.b << 7, 8;
  n.C << 9, 10;
  n.b_y << 11;
  ASSERT_EQ(n.num_params(), 11);
  VectorXd expected(11);
  expected << 1, 2, 3, 5, 4, 6, 7, 8, 9, 10, 11;
  const VectorXd theta = Params(n);
  EXPECT_TRUE(BitEqual(theta, expected));
  RnnNetwork m(2, 1, 1);
  m.SetParams(theta.data());
  EXPECT_TRUE(BitEqual(Params(m), theta));
  EXPECT_TRUE(BitEqual(m.U, n.U));
}

TEST(RnnNetwork, RandomIsSeededAndRefusesSizesOutOfRange) {
  EXPECT_TRUE(BitEqual(Params(RnnNetwork::Random(4, 1, 1, 7)), Params(RnnNetwork::Random(4, 1, 1, 7))));
  EXPECT_FALSE(BitEqual(Params(RnnNetwork::Random(4, 1, 1, 7)), Params(RnnNetwork::Random(4, 1, 1, 8))));
  const RnnNetwork r = RnnNetwork::Random(4, 1, 1, 7);
  EXPECT_LE(r.U.cwiseAbs().maxCoeff(), 0.5);  // uniform in ±1/√n_x = ±0.5
  EXPECT_EQ(r.b_y[0], 0.0);
  for (const auto& bad : {std::vector<int>{0, 1, 1}, {1001, 1, 1}, {2, 0, 1}, {2, 1, 0}}) {
    try {
      const RnnNetwork n(bad[0], bad[1], bad[2]);
      ADD_FAILURE() << "sizes " << bad[0] << ", " << bad[1] << ", " << bad[2] << " were accepted";
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find("allowed: 1 <= n_x <= 1000"), std::string::npos) << e.what();
    }
  }
}

// ---- the weights object ------------------------------------------------------------------------

TEST(RnnWeights, RoundTripIsExactAndNamesTheFields) {
  const RnnNetwork n = WideNetwork(3, 2, 2, 9);
  const std::string text = issmpc_rnn::RnnWeightsJson(n);
  for (const char* field : {"\"W\"", "\"U\"", "\"b\"", "\"C\"", "\"b_y\""}) {
    EXPECT_NE(text.find(field), std::string::npos) << field << " not in " << text;
  }
  const RnnNetwork m = issmpc_rnn::RnnFromWeightsJson(text, 3, 2, 2, "round trip");
  EXPECT_TRUE(BitEqual(Params(m), Params(n)));
}

// ---- the certificate (docs/models.md#rnn-certificate) ------------------------------------------

/// The 2-state network of the certificate tests: ‖U‖∞ = max(|0.5| + |−0.3|, |0.1| + |0.6|) = 0.8 and
/// ‖W‖∞ = max(1, 2) = 2, so ν = −0.2 and the δISS gain ‖W‖∞ / (1 − ‖U‖∞) = 10.
RnnNetwork HandMade() {
  RnnNetwork n(2, 1, 1);
  n.W << 1.0, -2.0;
  n.U << 0.5, -0.3, 0.1, 0.6;
  n.b << 0.2, -0.1;
  n.C << 1.0, 0.5;
  return n;
}

TEST(RnnCertificate, HandMadeWeightsGiveTheirInfinityNorms) {
  const issmpc_rnn::RnnCertificate c = issmpc_rnn::CertifyRnn(HandMade());
  EXPECT_DOUBLE_EQ(c.norm_U_inf, 0.8);
  EXPECT_DOUBLE_EQ(c.norm_W_inf, 2.0);
  EXPECT_DOUBLE_EQ(c.residual, -0.2);
  EXPECT_TRUE(c.delta_iss);
  EXPECT_TRUE(c.iss);
  EXPECT_NEAR(c.delta_iss_gain, 10.0, 1e-12);
  // ‖U‖∞ = 1.1 (the second row: |0.6| + |−0.5|): not certified, ν = +0.1, no finite gain.
  RnnNetwork over = HandMade();
  over.U(1, 0) = -0.5;
  const issmpc_rnn::RnnCertificate d = issmpc_rnn::CertifyRnn(over);
  EXPECT_NEAR(d.residual, 0.1, 1e-15);
  EXPECT_FALSE(d.delta_iss);
  EXPECT_FALSE(d.iss);
  EXPECT_TRUE(std::isinf(d.delta_iss_gain));
  EXPECT_NE(issmpc_rnn::RnnCertificateJson(d, 1.0).find("\"delta_iss_gain\": null"), std::string::npos);
  // ‖U‖∞ = 1 exactly is not a contraction: the condition is strict.
  over.U << 0.5, 0.5, 0.25, 0.25;
  EXPECT_EQ(issmpc_rnn::CertifyRnn(over).residual, 0.0);
  EXPECT_FALSE(issmpc_rnn::CertifyRnn(over).delta_iss);
}

TEST(RnnCertificate, CertifiedNetworksContractAndKeepTheUnitBox) {
  // The derivation of docs/models.md#rnn-certificate, step by step on random runs: from any two states
  // (even outside the box) under two inputs, ‖Δx⁺‖∞ ≤ ‖U‖∞‖Δx‖∞ + ‖W‖∞‖Δu‖∞, and x⁺ ∈ (−1, 1)ⁿ.
  Rng rng(11);
  for (int trial = 0; trial < 20; ++trial) {
    RnnNetwork n = WideNetwork(6, 2, 1, 100 + trial);
    n.U *= 0.9 / issmpc_rnn::CertifyRnn(n).norm_U_inf;
    const issmpc_rnn::RnnCertificate c = issmpc_rnn::CertifyRnn(n);
    ASSERT_TRUE(c.delta_iss);
    VectorXd x1 = RandomVec(rng, 6, -5, 5), x2 = RandomVec(rng, 6, -5, 5), n1(6), n2(6);
    for (int k = 0; k < 50; ++k) {
      const VectorXd u1 = RandomVec(rng, 2, -1, 1), u2 = RandomVec(rng, 2, -1, 1);
      n.Step(x1, u1, n1);
      n.Step(x2, u2, n2);
      const double bound =
          c.norm_U_inf * (x1 - x2).lpNorm<Eigen::Infinity>() + c.norm_W_inf * (u1 - u2).lpNorm<Eigen::Infinity>();
      ASSERT_LE((n1 - n2).lpNorm<Eigen::Infinity>(), bound * (1 + 1e-14) + 1e-300) << "trial " << trial;
      ASSERT_LT(n1.lpNorm<Eigen::Infinity>(), 1.0);
      x1 = n1;
      x2 = n2;
    }
  }
}

TEST(RnnPenalty, SmoothedResidualIsAnUpperBoundThatTendsToTheExactOne) {
  for (std::uint64_t seed = 20; seed < 30; ++seed) {
    const RnnNetwork n = WideNetwork(5, 1, 1, seed);
    const double exact = issmpc_rnn::RnnResidual(n.U, 0.0, nullptr);
    EXPECT_EQ(exact, issmpc_rnn::CertifyRnn(n).residual);
    double previous = 0;
    for (double delta : {0.5, 0.05, 0.01, 0.001, 1e-6}) {
      const double smooth = issmpc_rnn::RnnResidual(n.U, delta, nullptr);
      EXPECT_GE(smooth, exact) << "δ = " << delta;
      EXPECT_LE(smooth - exact, delta * (5 + std::log(5.0)) + 1e-15) << "δ = " << delta;  // rnn_certificate.h
      if (delta < 0.5) EXPECT_LE(smooth, previous);
      previous = smooth;
    }
  }
  // A row of zeros and a tie: still above, by at most the bound.
  MatrixXd U = MatrixXd::Zero(3, 3);
  U << 0.5, -0.5, 0, 0.5, 0.5, 0, 0, 0, 0;
  EXPECT_GE(issmpc_rnn::RnnResidual(U, 0.01, nullptr), 0.0);
  EXPECT_LE(issmpc_rnn::RnnResidual(U, 0.01, nullptr), 0.01 * (3 + std::log(3.0)));
}

TEST(RnnPenalty, SmoothedGradientMatchesCentralDifferencesAndExactIsASubgradient) {
  const RnnNetwork n = WideNetwork(5, 1, 1, 31);
  for (double delta : {0.5, 0.05, 0.01}) {
    MatrixXd G, fd(5, 5);
    issmpc_rnn::RnnResidual(n.U, delta, &G);
    for (int j = 0; j < 5; ++j)
      for (int i = 0; i < 5; ++i) {
        MatrixXd up = n.U, um = n.U;
        up(i, j) += kStep;
        um(i, j) -= kStep;
        fd(i, j) =
            (issmpc_rnn::RnnResidual(up, delta, nullptr) - issmpc_rnn::RnnResidual(um, delta, nullptr)) / (2 * kStep);
      }
    EXPECT_LE(RelativeError(G, fd), 1e-6) << "δ = " << delta;  // the δ = 0.01 softmax is steep: 1e-6
  }
  // δ = 0 away from ties and zeros: the derivative of ‖U‖∞ is sign(U) on the largest row.
  MatrixXd G;
  issmpc_rnn::RnnResidual(HandMade().U, 0.0, &G);
  MatrixXd expected(2, 2);
  expected << 1, -1, 0, 0;
  EXPECT_TRUE(BitEqual(G, expected));
  for (double bad : {-0.1, std::nan(""), HUGE_VAL}) {
    EXPECT_THROW(issmpc_rnn::RnnResidual(HandMade().U, bad, nullptr), std::invalid_argument);
  }
}

// ---- the sequence evaluator (docs/models.md#rnn-training) ------------------------------------------

struct FreeRun {
  MatrixXd u, y;
  VectorXd x0;
  int washout = 4;
};
FreeRun MakeRun(int T, int nu, int ny, int nx, std::uint64_t seed) {
  Rng rng(seed);
  return {RandomMat(rng, T, nu, -1, 1), RandomMat(rng, T, ny, -0.8, 0.8), RandomVec(rng, nx, -1, 1), 4};
}

TEST(RnnSequence, MseIsTheMeanSquaredResidualAndItsGradientMatchesCentralDifferences) {
  RnnNetwork n = WideNetwork(3, 2, 2, 41);
  n.U *= 0.7;  // a run that neither explodes nor saturates everywhere
  const FreeRun r = MakeRun(25, 2, 2, 3, 42);
  issmpc_rnn::RnnSequenceEvaluator eval;
  const int P = n.num_params(), R = (25 - r.washout) * 2;
  VectorXd grad = VectorXd::Zero(P), res(R);
  const double mse = eval.Mse(n, r.u, r.y, r.washout, r.x0, &grad);
  eval.Residuals(n, r.u, r.y, r.washout, r.x0, res.data(), nullptr);
  EXPECT_NEAR(mse, res.squaredNorm() / R, 1e-15 * (1 + mse));
  // The residual of sample k is y(k) − y_target(k) with y(k) from the free run, written out here.
  VectorXd x = r.x0;
  for (int k = 0; k < r.washout + 3; ++k) {
    if (k >= r.washout) {
      const VectorXd e = n.C * x + n.b_y - r.y.row(k).transpose();
      EXPECT_LE((res.segment(2 * (k - r.washout), 2) - e).cwiseAbs().maxCoeff(), 1e-14);
    }
    x = ReferenceStep(n, x, r.u.row(k).transpose());
  }
  const VectorXd theta = Params(n);
  VectorXd fd(P);
  for (int k = 0; k < P; ++k) {
    VectorXd tp = theta, tm = theta;
    tp[k] += kStep;
    tm[k] -= kStep;
    n.SetParams(tp.data());
    const double fp = eval.Mse(n, r.u, r.y, r.washout, r.x0, nullptr);
    n.SetParams(tm.data());
    fd[k] = (fp - eval.Mse(n, r.u, r.y, r.washout, r.x0, nullptr)) / (2 * kStep);
  }
  n.SetParams(theta.data());
  EXPECT_LE(RelativeError(grad, fd), kTolerance);
}

TEST(RnnSequence, ResidualJacobianMatchesCentralDifferences) {
  RnnNetwork n = WideNetwork(3, 2, 2, 43);
  n.U *= 0.7;
  const FreeRun r = MakeRun(25, 2, 2, 3, 44);
  issmpc_rnn::RnnSequenceEvaluator eval;
  const int P = n.num_params(), R = (25 - r.washout) * 2;
  VectorXd res(R), rp(R), rm(R);
  RowMajor J(R, P);
  eval.Residuals(n, r.u, r.y, r.washout, r.x0, res.data(), J.data());
  const VectorXd theta = Params(n);
  MatrixXd fd(R, P);
  for (int k = 0; k < P; ++k) {
    VectorXd tp = theta, tm = theta;
    tp[k] += kStep;
    tm[k] -= kStep;
    n.SetParams(tp.data());
    eval.Residuals(n, r.u, r.y, r.washout, r.x0, rp.data(), nullptr);
    n.SetParams(tm.data());
    eval.Residuals(n, r.u, r.y, r.washout, r.x0, rm.data(), nullptr);
    fd.col(k) = (rp - rm) / (2 * kStep);
  }
  n.SetParams(theta.data());
  EXPECT_LE(RelativeError(J, fd), kTolerance);
  // The MSE gradient is 2/R · Jᵀ r: the two derivatives agree with each other.
  VectorXd grad = VectorXd::Zero(P);
  eval.Mse(n, r.u, r.y, r.washout, r.x0, &grad);
  EXPECT_LE(RelativeError(grad, (2.0 / R) * J.transpose() * res), 1e-13);
}

TEST(RnnSequence, RefusesRunsThatDoNotFitTheNetwork) {
  const RnnNetwork n = WideNetwork(3, 2, 1, 45);
  const FreeRun r = MakeRun(10, 2, 1, 3, 46);
  issmpc_rnn::RnnSequenceEvaluator eval;
  VectorXd grad = VectorXd::Zero(n.num_params()), wrong = VectorXd::Zero(3);
  EXPECT_THROW(eval.Mse(n, r.u.leftCols(1), r.y, 2, r.x0, nullptr), std::invalid_argument);
  EXPECT_THROW(eval.Mse(n, r.u, r.y, 10, r.x0, nullptr), std::invalid_argument);
  EXPECT_THROW(eval.Mse(n, r.u, r.y, 2, r.x0, &wrong), std::invalid_argument);
  try {
    eval.Mse(n, r.u, r.y, -1, r.x0, &grad);
    ADD_FAILURE() << "washout −1 was accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("0 <= washout < T"), std::string::npos) << e.what();
  }
}

// ---- nothing allocates in the per-step loops -----------------------------------------------------

TEST(RnnAllocation, StepsAndSecondEvaluationsDoNotAllocate) {
#ifndef ISSMPC_MALLOC_COUNTER
  GTEST_SKIP() << "malloc counting is off under sanitizers";
#else
  const RnnNetwork n = WideNetwork(8, 1, 1, 47);
  const VectorXd x = VectorXd::Constant(8, 0.1), u = VectorXd::Constant(1, 0.3), lambda = VectorXd::Ones(8);
  VectorXd next(8), lx(8), lu(1), grad_step = VectorXd::Zero(n.offset_C());
  MatrixXd A(8, 8), B(8, 1);
  EXPECT_EQ(test::CountAllocations([&] { n.Step(x, u, next); }), 0);
  EXPECT_EQ(test::CountAllocations([&] { n.StepJacobians(x, u, next, A, B); }), 0);
  EXPECT_EQ(test::CountAllocations([&] { n.StepVjp(x, u, lambda, grad_step, lx, lu); }), 0);
  // The evaluator sizes its work arrays on the first call of a run's shape; the next run of that
  // shape, with gradient and Jacobian, allocates nothing (every step of it included).
  const FreeRun r = MakeRun(200, 1, 1, 8, 48);
  issmpc_rnn::RnnSequenceEvaluator eval;
  VectorXd grad = VectorXd::Zero(n.num_params()), res((200 - r.washout));
  RowMajor J(200 - r.washout, n.num_params());
  eval.Mse(n, r.u, r.y, r.washout, r.x0, &grad);
  eval.Residuals(n, r.u, r.y, r.washout, r.x0, res.data(), J.data());
  EXPECT_EQ(test::CountAllocations([&] { eval.Mse(n, r.u, r.y, r.washout, r.x0, &grad); }), 0);
  EXPECT_EQ(test::CountAllocations([&] { eval.Residuals(n, r.u, r.y, r.washout, r.x0, res.data(), J.data()); }), 0);
#endif
}

// ---- the plugin through the model seam -----------------------------------------------------------

std::unique_ptr<RecurrentModel> MakeRnn() { return test::BuildRegistry().CreateWithDefaults<RecurrentModel>("rnn"); }

std::string WeightsOf(const RnnNetwork& n) { return issmpc_rnn::RnnWeightsJson(n); }

TEST(RnnPlugin, IsClassRnnWithTheNetworksCertificateAndPenalty) {
  auto m = MakeRnn();
  m->LoadWeights(ModelShape{1, 1, {2}}, WeightsOf(HandMade()), "hand-made");
  EXPECT_EQ(m->class_name(), "rnn");
  EXPECT_EQ(m->state_dim(), 2);
  EXPECT_EQ(m->num_params(), 11);
  const ModelCertificate c = m->Certify(1.0);
  ASSERT_EQ(c.residual_names, std::vector<std::string>{"nu_delta_iss"});
  EXPECT_DOUBLE_EQ(c.residuals[0], -0.2);
  EXPECT_TRUE(c.delta_iss && c.iss);
  EXPECT_NE(c.json.find("\"norm_U_inf\": 0.80000000000000004"), std::string::npos) << c.json;
  VectorXd smooth;
  MatrixXd G;
  m->StabilityResiduals(1.0, 0.01, &smooth, &G);
  ASSERT_EQ(G.rows(), 11);
  EXPECT_EQ(G.topRows(2).cwiseAbs().maxCoeff(), 0.0);     // W does not enter ν
  EXPECT_EQ(G.bottomRows(5).cwiseAbs().maxCoeff(), 0.0);  // nor b, C, b_y
  MatrixXd d_U;
  issmpc_rnn::RnnResidual(HandMade().U, 0.01, &d_U);
  EXPECT_TRUE(BitEqual(G.middleRows(2, 4), Eigen::Map<const VectorXd>(d_U.data(), 4)));
  EXPECT_TRUE(BitEqual(m->StateBound(1.0), VectorXd::Ones(2)));
  const RecurrentModel::StackingInfo s = m->Stacking();
  EXPECT_EQ(s.feed_offset, 0);
  EXPECT_EQ(s.feed_size, 2);
  EXPECT_EQ(s.num_step_params, 8);  // W (2), U (4), b (2)
}

TEST(RnnPlugin, TrainingStartsCertifiedWithClearanceAndOnlyUIsShrunk) {
  auto plain = MakeRnn(), trained = MakeRnn();
  for (int nx : {2, 8, 16}) {
    const ModelShape shape{1, 1, {nx}};
    plain->Initialize(shape, 5);
    trained->InitializeForTraining(shape, 5, 1.0, 0.05);
    VectorXd a(plain->num_params()), b(trained->num_params());
    plain->GetParams(a);
    trained->GetParams(b);
    const int offset_U = nx, offset_b = nx + nx * nx;
    EXPECT_TRUE(BitEqual(a.head(offset_U), b.head(offset_U)));                        // W kept
    EXPECT_TRUE(BitEqual(a.tail(a.size() - offset_b), b.tail(b.size() - offset_b)));  // b, C, b_y kept
    const double nu = trained->Certify(1.0).residuals[0];
    EXPECT_LT(nu, -0.05) << "n_x = " << nx;
    EXPECT_GE(nu, -1.0);
  }
}

/// A whole issmpc-model file of class rnn with n_x = 2 and the given weights object.
std::string ModelFileText(const std::string& weights, const std::string& layers = "[2]") {
  return R"({"format": "issmpc-model", "version": 1, "class": "rnn", "layers": )" + layers +
         R"(, "nu": 1, "ny": 1, "weights": )" + weights +
         R"(, "normalization": {"u_min": [12.5], "u_max": [17], "y_min": [5.9], "y_max": [9.2]}})";
}

TEST(RnnPlugin, ModelFileRoundTripsThroughTheSeam) {
  ModelFile f;
  f.model_class = "rnn";
  f.model = MakeRnn();
  f.model->LoadWeights(ModelShape{1, 1, {2}}, WeightsOf(HandMade()), "hand-made");
  f.normalization.u_min = VectorXd::Constant(1, 12.5);
  f.normalization.u_max = VectorXd::Constant(1, 17.0);
  f.normalization.y_min = VectorXd::Constant(1, 5.9);
  f.normalization.y_max = VectorXd::Constant(1, 9.2);
  const std::string path = test::TempDir("rnn-file") + "/model.json";
  SaveAnyModelFile(f, path);
  const ModelFile g = LoadAnyModelFile(path, test::BuildRegistry());
  EXPECT_EQ(g.model_class, "rnn");
  VectorXd a(11), b(11);
  f.model->GetParams(a);
  g.model->GetParams(b);
  EXPECT_TRUE(BitEqual(a, b));
  std::ifstream in(path);
  const std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  EXPECT_NE(text.find("\"class\": \"rnn\""), std::string::npos) << text;
}

/// The InputError of loading `text` as a model file, or "" when it loads.
std::string LoadError(const std::string& text) {
  try {
    ParseAnyModelFile(text, "bad.json", test::BuildRegistry());
  } catch (const InputError& e) {
    return e.what();
  }
  return "";
}

/// The hand-made network's weights object without the field `skip`.
std::string WeightsWithout(const std::string& skip) {
  const RnnNetwork n = HandMade();
  WeightsWriter w;
  if (skip != "W") w.Matrix("W", n.W);
  if (skip != "U") w.Matrix("U", n.U);
  if (skip != "b") w.Vector("b", n.b);
  if (skip != "C") w.Matrix("C", n.C);
  if (skip != "b_y") w.Vector("b_y", n.b_y);
  return w.Json();
}

TEST(RnnPlugin, RefusesBadFilesAndShapesWithTheirMessages) {
  for (const std::string field : {"W", "U", "b", "C", "b_y"}) {
    const std::string e = LoadError(ModelFileText(WeightsWithout(field)));
    EXPECT_NE(e.find("bad.json: model file field 'weights." + field + "' is missing"), std::string::npos) << e;
  }
  const std::string good = WeightsOf(HandMade());
  const std::string wrong_size = LoadError(ModelFileText(good, "[3]"));  // a 2-state network read as 3 states
  EXPECT_NE(wrong_size.find("bad.json: model file field 'weights."), std::string::npos) << wrong_size;
  EXPECT_NE(wrong_size.find("must be a list of 3"), std::string::npos) << wrong_size;
  const std::string two_layers = LoadError(ModelFileText(good, "[2, 2]"));
  EXPECT_NE(two_layers.find("bad.json: the rnn model class has one layer (layers: [n_x]), got layers of 2"),
            std::string::npos)
      << two_layers;
  RnnNetwork nan = HandMade();
  nan.U(1, 1) = std::nan("");  // written as null
  const std::string not_finite = LoadError(ModelFileText(WeightsOf(nan)));
  EXPECT_NE(not_finite.find("bad.json: model file field 'weights.U[1][1]' is not finite"), std::string::npos)
      << not_finite;
  auto m = MakeRnn();
  try {
    m->Initialize(ModelShape{1, 1, {4, 4}}, 1);
    ADD_FAILURE() << "two layers were accepted";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("model shape: the rnn model class has one layer (layers: [n_x]), got layers "
                                         "of 2"),
              std::string::npos)
        << e.what();
  }
  for (const char* bad : {"{", "[]", "{}"}) EXPECT_THROW(m->LoadWeights(ModelShape{1, 1, {2}}, bad, "x"), InputError);
}

}  // namespace
}  // namespace issmpc
