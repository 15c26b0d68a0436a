// Tests of the ISS / δISS certificate (framework/src/certificate.cpp; paper, Section "LSTM networks";
// docs/paper-notes.md#sigma-bar-norms, docs/paper-notes.md#test-vector): the paper's test vector, the bounds of a
// hand-made network, Corollary 1 and Lemma 1 (Jury) on many random networks, the δISS property itself on simulated
// trajectories (Thm 2), the invariant set of x (eq. model:bound_x), and the exact gradients of r1, r2.
#include "issmpc/certificate.h"

#include <gtest/gtest.h>

#include <Eigen/Eigenvalues>
#include <Eigen/SVD>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <vector>

#include "issmpc/lstm.h"
#include "issmpc/rng.h"

namespace issmpc {
namespace {

using Eigen::Matrix2d;
using Eigen::MatrixXd;
using Eigen::Vector2d;
using Eigen::VectorXd;

double Logistic(double v) { return 1.0 / (1.0 + std::exp(-v)); }

VectorXd RandomVec(Rng& rng, int n, double lo, double hi) {
  VectorXd v(n);
  for (int i = 0; i < n; ++i) v[i] = rng.Uniform(lo, hi);
  return v;
}

// Largest singular value of a 2 × 2 matrix in closed form, independent of any SVD:
// σ_max² = (‖M‖_F² + √(‖M‖_F⁴ − 4 det²)) / 2.
double Norm2Of2x2(const Matrix2d& m) {
  const double f = m.squaredNorm(), d = m.determinant();
  return std::sqrt(0.5 * (f + std::sqrt(std::max(0.0, f * f - 4 * d * d))));
}

// Spectral radius by Eigen's general eigensolver (the reference for SpectralRadius2).
double EigenRho(const Matrix2d& m) {
  Eigen::EigenSolver<Matrix2d> es(m);
  return es.eigenvalues().cwiseAbs().maxCoeff();
}

// ---- docs/paper-notes.md#test-vector ----------------------------------------------------------------

LstmBounds PaperBounds() {
  // The trained network of Section "Identification" (docs/paper-notes.md#test-vector).
  LstmBounds b;
  b.sigma_g_f = 0.82;
  b.sigma_g_i = 0.51;
  b.sigma_c_c = 0.93;
  b.sigma_g_o = 0.61;
  b.norm_U_f = b.norm_U_i = b.norm_U_o = 0.01;
  b.norm_U_c = 0.4;
  return b;
}

TEST(CertificateErrata8, RecomputedValuesFromTheRoundedBounds) {
  const LstmCertificate c = CertifyBounds(PaperBounds());
  const double tol = 0.005;  // docs/paper-notes.md#test-vector: the inputs are rounded to two digits
  // Recomputed from the rounded inputs (docs/paper-notes.md#test-vector).
  EXPECT_NEAR(c.A_delta(0, 0), 0.820, tol);
  EXPECT_NEAR(c.A_delta(0, 1), 0.213, tol);
  EXPECT_NEAR(c.A_delta(1, 0), 0.500, tol);
  EXPECT_NEAR(c.A_delta(1, 1), 0.132, tol);
  EXPECT_NEAR(c.rho_A_delta, 0.950, tol);
  EXPECT_NEAR(c.r1, -0.050, tol);
  EXPECT_NEAR(c.r2, -0.998, tol);
  EXPECT_NEAR(c.sigma_c_x, 0.99, tol);  // the paper's σ̄_c^x
  // As printed in the paper (Section "Identification").
  EXPECT_NEAR(c.A_delta(0, 0), 0.819, tol);
  EXPECT_NEAR(c.A_delta(0, 1), 0.215, tol);
  EXPECT_NEAR(c.A_delta(1, 0), 0.502, tol);
  EXPECT_NEAR(c.A_delta(1, 1), 0.135, tol);
  EXPECT_NEAR(c.rho_A_delta, 0.95, tol);
  EXPECT_NEAR(c.r1, -0.049, tol);
  EXPECT_NEAR(c.r2, -0.997, tol);
  EXPECT_TRUE(c.delta_iss);
  EXPECT_TRUE(c.iss);
  // Invariant bound of x: 0.51·0.93 / (1 − 0.82) = 2.635 (eq. model:bound_x), by hand.
  EXPECT_NEAR(c.x_bound, 0.51 * 0.93 / 0.18, 1e-12);
  EXPECT_NEAR(c.sigma_c_x, std::tanh(0.51 * 0.93 / 0.18), 1e-12);
  EXPECT_NEAR(c.rho_A_delta, EigenRho(c.A_delta), 1e-12);
  EXPECT_EQ(c.u_max, 1.0);
}

// ---- Bounds of a hand-made network (docs/paper-notes.md#sigma-bar-norms) -----------------------------------

LstmModel HandMadeNet() {
  LstmModel m(2, 1, 1);
  // Gate f: row sums at u_max = 1: 0.5+0.4+1.0 = 1.9, 0.2+0.6+0.5 = 1.3.
  m.Wg(kGateF) << 0.5, -0.2;
  m.Ug(kGateF) << 0.1, -0.3, 0.4, 0.2;
  m.bg(kGateF) << 1.0, -0.5;
  // Gate i: 0.1+1.0+0.3 = 1.4, 1.0+0.2+0.1 = 1.3; at u_max = 3 the second row wins: 3.3 > 1.6.
  m.Wg(kGateI) << 0.1, 1.0;
  m.Ug(kGateI) << 0.5, 0.5, 0.1, 0.1;
  m.bg(kGateI) << 0.3, 0.1;
  // Gate o: 0.7+0.25+0.2 = 1.15, 0+0.9+0.1 = 1.0.
  m.Wg(kGateO) << -0.7, 0.0;
  m.Ug(kGateO) << 0.0, 0.25, -0.6, 0.3;
  m.bg(kGateO) << -0.2, 0.1;
  // Gate c: 0.3+0.9+0.05 = 1.25, 0.4+0.8+0.15 = 1.35; at u_max = 3: 1.85, 2.15.
  m.Wg(kGateC) << 0.3, -0.4;
  m.Ug(kGateC) << 0.8, -0.1, 0.2, 0.6;
  m.bg(kGateC) << 0.05, -0.15;
  m.C << 1.0, -1.0;
  m.b_y << 0.2;
  return m;
}

TEST(CertificateBounds, HandMadeNetworkInfNormsAndTwoNorms) {
  const LstmModel m = HandMadeNet();
  // ∞-norm of [W u_max, U, b]: largest row sum of absolute values (docs/paper-notes.md#sigma-bar-norms).
  EXPECT_NEAR(GateInfNorm(m, kGateF, 1.0), 1.9, 1e-15);
  EXPECT_NEAR(GateInfNorm(m, kGateI, 1.0), 1.4, 1e-15);
  EXPECT_NEAR(GateInfNorm(m, kGateO, 1.0), 1.15, 1e-15);
  EXPECT_NEAR(GateInfNorm(m, kGateC, 1.0), 1.35, 1e-15);
  // u_max scales the W column only (and may move the maximum to another row).
  EXPECT_NEAR(GateInfNorm(m, kGateF, 3.0), 1.5 + 0.4 + 1.0, 1e-15);
  EXPECT_NEAR(GateInfNorm(m, kGateI, 3.0), 3.0 + 0.2 + 0.1, 1e-15);
  EXPECT_NEAR(GateInfNorm(m, kGateO, 3.0), 2.1 + 0.25 + 0.2, 1e-15);
  EXPECT_NEAR(GateInfNorm(m, kGateC, 3.0), 1.2 + 0.8 + 0.15, 1e-15);

  const LstmBounds b = ComputeBounds(m);
  EXPECT_NEAR(b.sigma_g_f, Logistic(1.9), 1e-15);  // eq. (model:bound:sigma_g_f)
  EXPECT_NEAR(b.sigma_g_i, Logistic(1.4), 1e-15);
  EXPECT_NEAR(b.sigma_g_o, Logistic(1.15), 1e-15);   // eq. (model:bound:sigma_g_o)
  EXPECT_NEAR(b.sigma_c_c, std::tanh(1.35), 1e-15);  // eq. (model:bound:sigma_c_c)
  // Induced 2-norms (docs/paper-notes.md#sigma-bar-norms), closed form for 2 × 2.
  EXPECT_NEAR(b.norm_U_f, Norm2Of2x2(m.Ug(kGateF)), 1e-14);
  EXPECT_NEAR(b.norm_U_i, Norm2Of2x2(m.Ug(kGateI)), 1e-14);
  EXPECT_NEAR(b.norm_U_o, Norm2Of2x2(m.Ug(kGateO)), 1e-14);
  EXPECT_NEAR(b.norm_U_c, Norm2Of2x2(m.Ug(kGateC)), 1e-14);
  // U_f by hand: ‖U_f‖_F² = 0.30, det = 0.14 → σ² = (0.30 + √0.0116)/2.
  EXPECT_NEAR(b.norm_U_f, std::sqrt((0.30 + std::sqrt(0.0116)) / 2), 1e-14);
  // U_i = [[.5, .5], [.1, .1]] is rank one: ‖U_i‖ = ‖(.5,.1)‖·√2.
  EXPECT_NEAR(b.norm_U_i, std::sqrt(0.26) * std::sqrt(2.0), 1e-14);

  const LstmBounds b3 = ComputeBounds(m, 3.0);
  EXPECT_NEAR(b3.sigma_g_f, Logistic(2.9), 1e-15);
  EXPECT_NEAR(b3.sigma_g_i, Logistic(3.3), 1e-15);
  EXPECT_NEAR(b3.sigma_g_o, Logistic(2.55), 1e-15);
  EXPECT_NEAR(b3.sigma_c_c, std::tanh(2.15), 1e-15);
  EXPECT_EQ(b3.norm_U_c, b.norm_U_c);  // ‖U‖ does not depend on u_max

  const LstmCertificate c = Certify(m, 3.0);
  const LstmCertificate c_ref = CertifyBounds(b3, 3.0);
  EXPECT_EQ(c.u_max, 3.0);
  EXPECT_EQ(c.r1, c_ref.r1);
  EXPECT_EQ(c.r2, c_ref.r2);
  EXPECT_EQ(c.A_delta, c_ref.A_delta);
}

TEST(CertificateBounds, TwoNormsAgreeWithAnIndependentSvd) {
  for (std::uint64_t seed = 1; seed <= 5; ++seed) {
    const LstmModel m = LstmModel::Random(7, 2, 1, seed, 0.8);
    const LstmBounds b = ComputeBounds(m);
    const double norms[4] = {b.norm_U_f, b.norm_U_i, b.norm_U_o, b.norm_U_c};
    for (int g = 0; g < 4; ++g) {
      const MatrixXd U = m.Ug(static_cast<LstmGate>(g));
      Eigen::BDCSVD<MatrixXd> svd(U);  // divide-and-conquer, not the Jacobi SVD of certificate.cpp
      EXPECT_NEAR(norms[g], svd.singularValues()[0], 1e-12) << "gate " << g;
      // λ_max(UᵀU) by a self-adjoint eigensolver as a third opinion.
      Eigen::SelfAdjointEigenSolver<MatrixXd> es(U.transpose() * U);
      EXPECT_NEAR(norms[g], std::sqrt(es.eigenvalues().maxCoeff()), 1e-12) << "gate " << g;
    }
    // ∞-norms by an explicit concatenation [W u_max, U, b].
    for (int g = 0; g < 4; ++g) {
      const auto gate = static_cast<LstmGate>(g);
      MatrixXd cat(7, 2 + 7 + 1);
      cat << m.Wg(gate) * 1.7, m.Ug(gate), m.bg(gate);
      EXPECT_NEAR(GateInfNorm(m, gate, 1.7), cat.cwiseAbs().rowwise().sum().maxCoeff(), 1e-14);
    }
  }
}

// ---- Certificate structure on many random networks ---------------------------------------------------

TEST(CertificateRandomNetworks, Corollary1AndJuryEquivalences) {
  Rng rng(2024, 1);
  int n_delta = 0, n_not_delta = 0, n_iss = 0, n_not_iss = 0, skipped = 0;
  const int kNetworks = 2000;
  for (int t = 0; t < kNetworks; ++t) {
    const int nx = static_cast<int>(rng.UniformInt(1, 7)), nu = static_cast<int>(rng.UniformInt(1, 2));
    const double scale = std::exp(rng.Uniform(std::log(0.03), std::log(3.0)));
    const double u_max = rng.Uniform() < 0.8 ? 1.0 : rng.Uniform(0.5, 2.0);
    const LstmModel m = LstmModel::Random(nx, nu, 1, 10000 + t, scale);
    const LstmCertificate c = Certify(m, u_max);
    const LstmBounds& b = c.bounds;
    // Thm 1 / Thm 2 matrices as defined in eqs. (iss:A), (deltaiss:A).
    // 1 − σ̄_g^f as the certificate computes it (σ(−s_f), no cancellation).
    ASSERT_NEAR(b.one_minus_sigma_g_f, 1 - b.sigma_g_f, 1e-15);
    const double q = b.sigma_g_i * b.sigma_c_c / b.one_minus_sigma_g_f;
    const double sx = std::tanh(q);
    const double alpha = 0.25 * b.norm_U_f * q + b.sigma_g_i * b.norm_U_c + 0.25 * b.norm_U_i * b.sigma_c_c;
    ASSERT_NEAR(c.x_bound, q, 1e-12 * (1 + q));
    ASSERT_NEAR(c.sigma_c_x, sx, 1e-14);
    ASSERT_NEAR(c.alpha, alpha, 1e-12 * (1 + alpha));
    Matrix2d A, Ad;
    A << b.sigma_g_f, b.sigma_g_i * b.norm_U_c, b.sigma_g_o * b.sigma_g_f, b.sigma_g_o * b.sigma_g_i * b.norm_U_c;
    Ad << b.sigma_g_f, alpha, b.sigma_g_o * b.sigma_g_f, alpha * b.sigma_g_o + 0.25 * sx * b.norm_U_o;
    ASSERT_LT((c.A - A).cwiseAbs().maxCoeff(), 1e-12);
    ASSERT_LT((c.A_delta - Ad).cwiseAbs().maxCoeff(), 1e-12 * (1 + alpha));
    ASSERT_NEAR(c.rho_A, EigenRho(A), 1e-10 * (1 + c.rho_A));
    ASSERT_NEAR(c.rho_A_delta, EigenRho(Ad), 1e-10 * (1 + c.rho_A_delta));
    // r1, r2 of Section "Identification".
    ASSERT_NEAR(c.r1, -1 + b.sigma_g_f + alpha * b.sigma_g_o + 0.25 * sx * b.norm_U_o * (1 - b.sigma_g_f),
                1e-12 * (1 + std::abs(c.r1)));
    ASSERT_NEAR(c.r2, 0.25 * b.sigma_g_f * sx * b.norm_U_o - 1, 1e-14);
    ASSERT_EQ(c.delta_iss, c.r1 < 0 && c.r2 < 0);
    ASSERT_EQ(c.iss, c.iss_residual < 0);

    // Corollary 1: δISS condition ⇒ ISS condition.
    if (c.delta_iss) {
      EXPECT_TRUE(c.iss) << "network " << t << ": r1 = " << c.r1 << ", iss_residual = " << c.iss_residual;
    }
    // Prop 1 ⇔ ρ(A) < 1 (A has rank one: ρ(A) = trace, so the residual is ρ(A) − 1), and
    // Prop 2 ⇔ ρ(A_δ) < 1 (Lemma 1, Jury), away from the boundary.
    if (std::abs(c.rho_A - 1) > 1e-9 && std::abs(c.iss_residual) > 1e-9) {
      EXPECT_EQ(c.iss, c.rho_A < 1) << "network " << t;
    } else {
      ++skipped;
    }
    EXPECT_NEAR(c.iss_residual, c.rho_A - 1, 1e-12);
    if (std::abs(c.rho_A_delta - 1) > 1e-9 && std::abs(c.r1) > 1e-9) {
      EXPECT_EQ(c.delta_iss, c.rho_A_delta < 1)
          << "network " << t << ": r1 = " << c.r1 << ", ρ(A_δ) = " << c.rho_A_delta;
    } else {
      ++skipped;
    }
    (c.delta_iss ? n_delta : n_not_delta)++;
    (c.iss ? n_iss : n_not_iss)++;
  }
  std::printf("[ cert ] %d networks: delta_iss %d/%d, iss %d/%d, %d boundary cases skipped\n", kNetworks, n_delta,
              n_not_delta, n_iss, n_not_iss, skipped);
  // Both outcomes occur, and ISS-but-not-δISS too (Corollary 1 is not an equivalence).
  EXPECT_GT(n_delta, 100);
  EXPECT_GT(n_not_delta, 100);
  EXPECT_GT(n_iss, 100);
  EXPECT_GT(n_not_iss, 100);
  EXPECT_GT(n_iss, n_delta);
}

TEST(CertificateSpectralRadius2, RealAndComplexEigenvaluesAgainstEigenSolver) {
  Matrix2d m;
  m << 2, 1, 1, 3;  // real, symmetric: (5 ± √5)/2
  EXPECT_NEAR(SpectralRadius2(m), (5 + std::sqrt(5.0)) / 2, 1e-14);
  m << -3, 0, 0, 1;  // a negative eigenvalue dominates
  EXPECT_NEAR(SpectralRadius2(m), 3.0, 1e-14);
  m << 0.5, -0.8, 0.8, 0.5;  // complex pair 0.5 ± 0.8i
  EXPECT_NEAR(SpectralRadius2(m), std::sqrt(0.89), 1e-14);
  m << 0, 1, -1, 0;  // ±i
  EXPECT_NEAR(SpectralRadius2(m), 1.0, 1e-14);
  m << 0.7, 1, 0, 0.7;  // defective, repeated eigenvalue
  EXPECT_NEAR(SpectralRadius2(m), 0.7, 1e-7);
  m.setZero();
  EXPECT_EQ(SpectralRadius2(m), 0.0);
  Rng rng(99, 2);
  int n_complex = 0;
  for (int t = 0; t < 1000; ++t) {
    for (int i = 0; i < 4; ++i) m(i / 2, i % 2) = rng.Uniform(-2, 2);
    const double tr = m.trace(), det = m.determinant();
    if (tr * tr / 4 - det < 0) ++n_complex;
    EXPECT_NEAR(SpectralRadius2(m), EigenRho(m), 1e-11 * (1 + EigenRho(m))) << m;
  }
  EXPECT_GT(n_complex, 100);
  EXPECT_LT(n_complex, 900);
}

// ---- δISS property on trajectories (Thm 2, Def. δISS) ----------------------------------------------

// A δISS network close to the boundary of the certified region: random weights, all scaled down by
// 0.95 per trial until r1 < 0 and r2 < 0.
LstmModel NearBoundaryDeltaIssNet(int nx, int nu, std::uint64_t seed, LstmCertificate* cert) {
  const LstmModel base = LstmModel::Random(nx, nu, 1, seed, 1.5);
  const VectorXd theta = base.params();
  LstmModel m = base;
  for (double s = 1.0; s > 1e-3; s *= 0.95) {
    const VectorXd t = s * theta;
    m.SetParams(t.data());
    *cert = Certify(m);
    if (cert->delta_iss) return m;
  }
  ADD_FAILURE() << "no δISS scaling found";
  return m;
}

double Norm2(const MatrixXd& M) { return M.size() ? Eigen::JacobiSVD<MatrixXd>(M).singularValues()[0] : 0.0; }

// B_δ of the proof of Thm 2: [β; β σ̄_g^o + ¼ σ̄_c^x ‖W_o‖],
// β = ¼ ‖W_f‖ σ̄_g^i σ̄_c^c / (1 − σ̄_g^f) + σ̄_g^i ‖W_c‖ + ¼ ‖W_i‖ σ̄_c^c.
Vector2d BDelta(const LstmModel& m, const LstmCertificate& c) {
  const LstmBounds& b = c.bounds;
  const double beta = 0.25 * Norm2(m.Wg(kGateF)) * c.x_bound + b.sigma_g_i * Norm2(m.Wg(kGateC)) +
                      0.25 * Norm2(m.Wg(kGateI)) * b.sigma_c_c;
  return Vector2d(beta, beta * b.sigma_g_o + 0.25 * c.sigma_c_x * Norm2(m.Wg(kGateO)));
}

struct Trajectory {
  std::vector<VectorXd> x, xi;
};
Trajectory RunNetwork(const LstmModel& m, const VectorXd& x0, const VectorXd& xi0, const MatrixXd& u) {
  Trajectory tr;
  VectorXd x = x0, xi = xi0;
  tr.x.push_back(x);
  tr.xi.push_back(xi);
  for (Eigen::Index k = 0; k < u.rows(); ++k) {
    const VectorXd uk = u.row(k).transpose();
    m.Step(x, xi, uk, x, xi);
    tr.x.push_back(x);
    tr.xi.push_back(xi);
  }
  return tr;
}

MatrixXd RandomInputs(Rng& rng, int T, int nu) {
  MatrixXd u(T, nu);
  for (int k = 0; k < T; ++k)
    for (int c = 0; c < nu; ++c) u(k, c) = rng.Uniform(-1, 1);
  return u;
}

TEST(CertificateDeltaIssProperty, SameInputTrajectoriesContractAsAdeltaPowers) {
  const int nx = 7;
  // Once the two runs agree to rounding, their difference is rounding noise while A_δ^k d(0) keeps
  // shrinking: an absolute slack far below every asserted contraction.
  const double kRoundoff = 1e-12;
  double worst_ratio = 0, worst_rho = 0;
  for (std::uint64_t seed = 1; seed <= 6; ++seed) {
    for (int nu : {1, 2}) {
      LstmCertificate c;
      const LstmModel m = NearBoundaryDeltaIssNet(nx, nu, 500 + seed, &c);
      ASSERT_TRUE(c.delta_iss);
      worst_rho = std::max(worst_rho, c.rho_A_delta);
      // Long enough that ρ(A_δ)^T < 1e-9: the comparison system alone then forces d(T) → 0.
      const int T = std::max(500, static_cast<int>(std::ceil(std::log(1e-9) / std::log(c.rho_A_delta))));
      Rng rng(seed, 600 + nu);
      const MatrixXd u = RandomInputs(rng, T, nu);
      // Initial states in the invariant set: |x_j| ≤ x_bound, ξ ∈ (−1, 1); one pair at the corners.
      VectorXd x1 = RandomVec(rng, nx, -c.x_bound, c.x_bound), x2 = RandomVec(rng, nx, -c.x_bound, c.x_bound);
      VectorXd xi1 = RandomVec(rng, nx, -0.999, 0.999), xi2 = RandomVec(rng, nx, -0.999, 0.999);
      if (seed == 1) {
        x1.setConstant(c.x_bound);
        x2.setConstant(-c.x_bound);
        xi1.setConstant(0.999);
        xi2.setConstant(-0.999);
      }
      const Trajectory a = RunNetwork(m, x1, xi1, u), b = RunNetwork(m, x2, xi2, u);
      Vector2d e((a.x[0] - b.x[0]).norm(), (a.xi[0] - b.xi[0]).norm());  // e(k) = A_δ^k d(0)
      const double d0 = e.norm();
      for (int k = 0; k <= T; ++k) {
        const Vector2d d((a.x[k] - b.x[k]).norm(), (a.xi[k] - b.xi[k]).norm());
        ASSERT_LE(d[0], e[0] * (1 + 1e-9) + kRoundoff) << "seed " << seed << " nu " << nu << " k " << k;
        ASSERT_LE(d[1], e[1] * (1 + 1e-9) + kRoundoff) << "seed " << seed << " nu " << nu << " k " << k;
        if (k > 0 && e.norm() > 1e-6) worst_ratio = std::max(worst_ratio, d.norm() / e.norm());
        e = c.A_delta * e;
      }
      // The difference vanishes (β_δ ∈ KL): after T steps it is tiny relative to the start.
      const Vector2d dT((a.x[T] - b.x[T]).norm(), (a.xi[T] - b.xi[T]).norm());
      EXPECT_LT(dT.norm(), 1e-6 * d0) << "seed " << seed << " nu " << nu << " ρ(A_δ) = " << c.rho_A_delta;
    }
  }
  std::printf("[ cert ] same input: worst ρ(A_δ) %.4f, worst ‖d(k)‖/‖A_δ^k d(0)‖ %.3f\n", worst_rho, worst_ratio);
  EXPECT_GT(worst_rho, 0.5);  // the networks are not trivially contracting
}

TEST(CertificateDeltaIssProperty, DifferentInputsStayWithinTheTheorem2ComparisonSystem) {
  const int nx = 7, T = 400;
  double worst_ratio = 0;
  for (std::uint64_t seed = 1; seed <= 6; ++seed) {
    for (int nu : {1, 2}) {
      LstmCertificate c;
      const LstmModel m = NearBoundaryDeltaIssNet(nx, nu, 700 + seed, &c);
      ASSERT_TRUE(c.delta_iss);
      const Vector2d Bd = BDelta(m, c);
      Rng rng(seed, 800 + nu);
      for (int variant = 0; variant < 2; ++variant) {
        // Variant 0: independent inputs; variant 1: u2 = u1 + a small perturbation (kept in [−1, 1]).
        const MatrixXd u1 = RandomInputs(rng, T, nu);
        MatrixXd u2 = variant == 0 ? RandomInputs(rng, T, nu) : u1;
        if (variant == 1)
          for (int k = 0; k < T; ++k)
            for (int cc = 0; cc < nu; ++cc) u2(k, cc) = std::clamp(u1(k, cc) + rng.Uniform(-0.01, 0.01), -1.0, 1.0);
        const VectorXd x1 = RandomVec(rng, nx, -c.x_bound, c.x_bound), x2 = RandomVec(rng, nx, -c.x_bound, c.x_bound);
        const VectorXd xi1 = RandomVec(rng, nx, -0.999, 0.999), xi2 = RandomVec(rng, nx, -0.999, 0.999);
        const Trajectory a = RunNetwork(m, x1, xi1, u1), b = RunNetwork(m, x2, xi2, u2);
        // e(k+1) = A_δ e(k) + B_δ ‖u1(k) − u2(k)‖, e(0) = d(0): an upper bound of d(k) componentwise.
        Vector2d e((a.x[0] - b.x[0]).norm(), (a.xi[0] - b.xi[0]).norm());
        for (int k = 0; k <= T; ++k) {
          const Vector2d d((a.x[k] - b.x[k]).norm(), (a.xi[k] - b.xi[k]).norm());
          ASSERT_LE(d[0], e[0] * (1 + 1e-9)) << "seed " << seed << " nu " << nu << " variant " << variant << " k " << k;
          ASSERT_LE(d[1], e[1] * (1 + 1e-9)) << "seed " << seed << " nu " << nu << " variant " << variant << " k " << k;
          if (k > 0) worst_ratio = std::max(worst_ratio, std::max(d[0] / e[0], d[1] / e[1]));
          if (k < T) e = c.A_delta * e + Bd * (u1.row(k) - u2.row(k)).norm();
        }
        // With small input differences the trajectories end close (γ_δ of a small argument).
        if (variant == 1) {
          const double du = (u1 - u2).rowwise().norm().maxCoeff();
          const Vector2d gain = (Matrix2d::Identity() - c.A_delta).inverse() * Bd;  // steady state of e
          const Vector2d dT((a.x[T] - b.x[T]).norm(), (a.xi[T] - b.xi[T]).norm());
          EXPECT_LE(dT[0], gain[0] * du * (1 + 1e-6) + 1e-12);
          EXPECT_LE(dT[1], gain[1] * du * (1 + 1e-6) + 1e-12);
        }
      }
    }
  }
  std::printf("[ cert ] different inputs: worst d(k)/e(k) componentwise %.3f\n", worst_ratio);
}

TEST(CertificateInvariantSet, XStaysInTheCertifiedBoxAndXiInTheOpenCube) {
  Rng rng(31, 3);
  int checked = 0;
  for (std::uint64_t seed = 1; seed <= 40; ++seed) {
    const int nx = static_cast<int>(rng.UniformInt(1, 7)), nu = static_cast<int>(rng.UniformInt(1, 2));
    const double scale = std::exp(rng.Uniform(std::log(0.1), std::log(1.5)));
    const LstmModel m = LstmModel::Random(nx, nu, 1, 900 + seed, scale);
    const LstmCertificate c = Certify(m);  // eq. (model:bound_x) holds for every network, δISS or not
    ASSERT_TRUE(std::isfinite(c.x_bound));
    for (int start = 0; start < 3; ++start) {
      VectorXd x(nx), xi(nx);
      if (start == 0) {
        x.setConstant(c.x_bound);  // on the boundary
        xi.setConstant(0.999);
      } else if (start == 1) {
        for (int j = 0; j < nx; ++j) x[j] = (j % 2 ? -1 : 1) * c.x_bound;
        xi = RandomVec(rng, nx, -0.999, 0.999);
      } else {
        x = RandomVec(rng, nx, -c.x_bound, c.x_bound);
        xi = RandomVec(rng, nx, -0.999, 0.999);
      }
      VectorXd u(nu);
      for (int k = 0; k < 300; ++k) {
        // Inputs at the corners of U half of the time: where the bounds are tightest.
        for (int cc = 0; cc < nu; ++cc) u[cc] = k % 2 ? rng.Uniform(-1, 1) : (rng.Uniform() < 0.5 ? -1.0 : 1.0);
        m.Step(x, xi, u, x, xi);
        ASSERT_LE(x.cwiseAbs().maxCoeff(), c.x_bound * (1 + 1e-12)) << "seed " << seed << " k " << k;
        ASSERT_LT(xi.cwiseAbs().maxCoeff(), 1.0) << "seed " << seed << " k " << k;
        // |tanh(x_j)| ≤ σ̄_c^x, eq. (model:bound:sigma_c_x).
        ASSERT_LE(x.array().tanh().abs().maxCoeff(), c.sigma_c_x * (1 + 1e-12));
        ++checked;
      }
    }
  }
  EXPECT_EQ(checked, 40 * 3 * 300);
}

// ---- Exact gradients of r1, r2 -----------------------------------------------------------------------

// True when the ∞-norm maximum row and the top singular value are unique with a margin, and no
// weight in W, U, b is near 0 (the kink of |·|): there r1, r2 are differentiable.
bool Smooth(const LstmModel& m, double u_max) {
  const int n = m.nx();
  for (int g = 0; g < 4; ++g) {
    const auto gate = static_cast<LstmGate>(g);
    std::vector<double> rows(n);
    for (int j = 0; j < n; ++j)
      rows[j] =
          m.Wg(gate).row(j).cwiseAbs().sum() * u_max + m.Ug(gate).row(j).cwiseAbs().sum() + std::abs(m.bg(gate)[j]);
    std::sort(rows.rbegin(), rows.rend());
    if (n > 1 && rows[0] - rows[1] < 1e-3) return false;
    const VectorXd sv = Eigen::JacobiSVD<MatrixXd>(m.Ug(gate)).singularValues();
    if (n > 1 && sv[0] - sv[1] < 1e-3) return false;
  }
  const VectorXd theta = m.params();
  return theta.head(m.offset_C()).cwiseAbs().minCoeff() > 1e-4;
}

TEST(CertificateGradients, DeltaIssResidualGradientsMatchFiniteDifferencesOfCertify) {
  double worst = 0;
  int networks = 0, regenerated = 0, params = 0;
  for (int nx : {1, 3, 7}) {
    for (int nu : {1, 2}) {
      for (double u_max : {1.0, 2.0}) {
        std::uint64_t seed = 1000 + 10 * nx + nu;
        LstmModel m = LstmModel::Random(nx, nu, 1, seed, 0.7);
        while (!Smooth(m, u_max)) {
          m = LstmModel::Random(nx, nu, 1, ++seed, 0.7);
          ++regenerated;
        }
        double r1, r2;
        VectorXd g1, g2;
        DeltaIssResidualGradients(m, u_max, &r1, &r2, &g1, &g2);
        const LstmCertificate c = Certify(m, u_max);
        EXPECT_NEAR(r1, c.r1, 1e-15);
        EXPECT_NEAR(r2, c.r2, 1e-15);
        double r1n, r2n;
        DeltaIssResidualGradients(m, u_max, &r1n, &r2n, nullptr, nullptr);
        EXPECT_EQ(r1n, r1);
        EXPECT_EQ(r2n, r2);
        const int P = m.num_params();
        ASSERT_EQ(g1.size(), P);
        ASSERT_EQ(g2.size(), P);
        const VectorXd theta = m.params();
        LstmModel mp = m;
        const double h = 1e-6;
        for (int p = 0; p < P; ++p) {
          VectorXd t = theta;
          t[p] += h;
          mp.SetParams(t.data());
          const LstmCertificate cp = Certify(mp, u_max);
          t[p] = theta[p] - h;
          mp.SetParams(t.data());
          const LstmCertificate cm = Certify(mp, u_max);
          const double fd1 = (cp.r1 - cm.r1) / (2 * h), fd2 = (cp.r2 - cm.r2) / (2 * h);
          const double e1 = std::abs(g1[p] - fd1) / std::max(1.0, std::abs(fd1));
          const double e2 = std::abs(g2[p] - fd2) / std::max(1.0, std::abs(fd2));
          worst = std::max({worst, e1, e2});
          EXPECT_LT(e1, 1e-6) << "∂r1/∂θ[" << p << "] nx=" << nx << " nu=" << nu << " u_max=" << u_max;
          EXPECT_LT(e2, 1e-6) << "∂r2/∂θ[" << p << "] nx=" << nx << " nu=" << nu << " u_max=" << u_max;
        }
        // C and b_y do not enter the certificate.
        EXPECT_EQ(g1.tail(P - m.offset_C()).cwiseAbs().maxCoeff(), 0.0);
        // r1 depends on U_o only through ‖U_o‖ and on every gate's bound: a nonzero gradient.
        EXPECT_GT(g1.head(m.offset_C()).cwiseAbs().maxCoeff(), 1e-6);
        ++networks;
        params += P;
      }
    }
  }
  std::printf("[ fd ] r1/r2 gradients: %d networks (%d regenerated), %d parameters, worst error %.2e\n", networks,
              regenerated, params, worst);
}

// A saturated forget gate (∞-norm ≈ 50, σ̄_g^f rounds to 1 in double) must still give finite bounds:
// 1 − σ̄_g^f is computed as σ(−s) (found by the rmsprop trainer's divergence runs).
TEST(Certificate, SaturatedForgetGateStaysFinite) {
  LstmModel m = LstmModel::Random(3, 1, 1, 5, 0.1);
  m.bg(kGateF).setConstant(50.0);
  const LstmCertificate c = Certify(m, 1.0);
  EXPECT_TRUE(std::isfinite(c.x_bound));
  EXPECT_TRUE(std::isfinite(c.r1));
  EXPECT_GT(c.r1, 0.0);
  EXPECT_FALSE(c.delta_iss);
  double r1 = 0, r2 = 0;
  Eigen::VectorXd g1, g2;
  DeltaIssResidualGradients(m, 1.0, &r1, &r2, &g1, &g2);
  EXPECT_TRUE(std::isfinite(r1));
  EXPECT_TRUE(g1.allFinite());
}

}  // namespace
}  // namespace issmpc
