// Tests of the GRU's ISS / δISS certificate (framework/src/model/gru_certificate.cpp;
// docs/models.md#gru-certificate): the bounds of a hand-made network, bounds given by hand, the
// authors' published GRU (docs/models.md#gru-anchors), the one-step contraction the δISS condition
// stands for (on a reference step of the equations), the exact (sub)gradients and their smooth upper
// bound by finite differences, large gate arguments, and the argument checks.
#include "issmpc/gru_certificate.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <limits>
#include <nlohmann/json.hpp>
#include <stdexcept>
#include <string>

#include "issmpc/gru.h"
#include "issmpc/rng.h"
#include "test_util.h"

namespace issmpc {

namespace {

using Eigen::MatrixXd;
using Eigen::VectorXd;

double Logistic(double v) { return 1.0 / (1.0 + std::exp(-v)); }

int NumParams(const GruModel& m) { return m.offset_by() + m.ny(); }

// θ = [vec(W); vec(U); b; vec(C); b_y] (column-major vec) from the offsets of gru.h, written here
// independently of GruModel::GetParams/SetParams.
VectorXd ParamsOf(const GruModel& m) {
  VectorXd t(NumParams(m));
  Eigen::Map<MatrixXd>(t.data() + m.offset_W(), m.W.rows(), m.W.cols()) = m.W;
  Eigen::Map<MatrixXd>(t.data() + m.offset_U(), m.U.rows(), m.U.cols()) = m.U;
  t.segment(m.offset_b(), m.b.size()) = m.b;
  Eigen::Map<MatrixXd>(t.data() + m.offset_C(), m.C.rows(), m.C.cols()) = m.C;
  t.segment(m.offset_by(), m.b_y.size()) = m.b_y;
  return t;
}

void SetParamsOf(GruModel* m, const VectorXd& t) {
  m->W = Eigen::Map<const MatrixXd>(t.data() + m->offset_W(), m->W.rows(), m->W.cols());
  m->U = Eigen::Map<const MatrixXd>(t.data() + m->offset_U(), m->U.rows(), m->U.cols());
  m->b = t.segment(m->offset_b(), m->b.size());
  m->C = Eigen::Map<const MatrixXd>(t.data() + m->offset_C(), m->C.rows(), m->C.cols());
  m->b_y = t.segment(m->offset_by(), m->b_y.size());
}

// Weights uniform in [−scale, scale].
GruModel RandomGru(Rng& rng, int nx, int nu, int ny, double scale) {
  GruModel m(nx, nu, ny);
  VectorXd t(NumParams(m));
  for (int i = 0; i < t.size(); ++i) t[i] = rng.Uniform(-scale, scale);
  SetParamsOf(&m, t);
  return m;
}

// Reference step of the GRU equations of docs/models.md (test-only, independent of gru.cpp):
// x⁺ = z∘x + (1 − z)∘r.
VectorXd ReferenceStep(const GruModel& m, const VectorXd& x, const VectorXd& u) {
  const auto sig = [](const VectorXd& v) { return VectorXd((1.0 + (-v.array()).exp()).inverse()); };
  const VectorXd z = sig(m.Wg(kGruGateZ) * u + m.Ug(kGruGateZ) * x + m.bg(kGruGateZ));
  const VectorXd f = sig(m.Wg(kGruGateF) * u + m.Ug(kGruGateF) * x + m.bg(kGruGateF));
  const VectorXd r =
      (m.Wg(kGruGateR) * u + m.Ug(kGruGateR) * f.cwiseProduct(x) + m.bg(kGruGateR)).array().tanh().matrix();
  return z.cwiseProduct(x) + (VectorXd::Ones(x.size()) - z).cwiseProduct(r);
}

// The update-gate blocks negated: the z ↔ 1 − z convention of other public code (docs/models.md#gru-convention).
GruModel SwapUpdateConvention(GruModel m) {
  m.Wg(kGruGateZ) *= -1.0;
  m.Ug(kGruGateZ) *= -1.0;
  m.bg(kGruGateZ) *= -1.0;
  return m;
}

bool AllNotNaN(const VectorXd& v) { return !v.array().isNaN().any(); }

// ---- Bounds of a hand-made network ----------------------------------------------------------------

GruModel HandMadeGru() {
  GruModel m(2, 1, 1);
  // Gate z: row sums at u_max = 1: 0.5+0.4+1.0 = 1.9, 0.2+0.6+0.5 = 1.3; at u_max = 3: 2.9, 1.7.
  // ‖U_z‖∞ = 0.6 comes from the second row, the gate's ∞-norm from the first.
  m.Wg(kGruGateZ) << 0.5, -0.2;
  m.Ug(kGruGateZ) << 0.1, -0.3, 0.4, 0.2;
  m.bg(kGruGateZ) << 1.0, -0.5;
  // Gate f: 0.1+1.0+0.3 = 1.4, 1.0+0.2+0.1 = 1.3; at u_max = 3 the second row wins: 3.3 > 1.6. ‖U_f‖∞ = 1.0.
  m.Wg(kGruGateF) << 0.1, 1.0;
  m.Ug(kGruGateF) << 0.5, 0.5, 0.1, 0.1;
  m.bg(kGruGateF) << 0.3, 0.1;
  // Candidate r: 0.7+0.25+0.2 = 1.15, 0+0.9+0.1 = 1.0; at u_max = 3: 2.55, 1.0. ‖U_r‖∞ = 0.9.
  m.Wg(kGruGateR) << -0.7, 0.0;
  m.Ug(kGruGateR) << 0.0, 0.25, -0.6, 0.3;
  m.bg(kGruGateR) << -0.2, 0.1;
  m.C << 1.0, -1.0;
  m.b_y << 0.2;
  return m;
}

TEST(GruCertificateBounds, HandMadeNetworkNormsBoundsAndResiduals) {
  const GruModel m = HandMadeGru();
  EXPECT_NEAR(GruGateInfNorm(m, kGruGateZ), 1.9, 1e-15);
  EXPECT_NEAR(GruGateInfNorm(m, kGruGateF), 1.4, 1e-15);
  EXPECT_NEAR(GruGateInfNorm(m, kGruGateR), 1.15, 1e-15);
  EXPECT_NEAR(GruGateInfNorm(m, kGruGateZ, 3.0), 2.9, 1e-15);
  EXPECT_NEAR(GruGateInfNorm(m, kGruGateF, 3.0), 3.3, 1e-15);
  EXPECT_NEAR(GruGateInfNorm(m, kGruGateR, 3.0), 2.55, 1e-15);

  const GruBounds b = ComputeGruBounds(m);
  EXPECT_NEAR(b.sigma_z, Logistic(1.9), 1e-15);
  EXPECT_NEAR(b.one_minus_sigma_z, 1.0 - Logistic(1.9), 1e-15);
  EXPECT_NEAR(b.sigma_f, Logistic(1.4), 1e-15);
  EXPECT_NEAR(b.phi_r, std::tanh(1.15), 1e-15);
  EXPECT_NEAR(b.norm_U_z, 0.6, 1e-15);
  EXPECT_NEAR(b.norm_U_f, 1.0, 1e-15);
  EXPECT_NEAR(b.norm_U_r, 0.9, 1e-15);

  const GruCertificate c = CertifyGru(m);
  EXPECT_EQ(c.u_max, 1.0);
  EXPECT_EQ(c.x_bound, 1.0);
  const double nu_iss = 0.9 * Logistic(1.4) - 1;
  const double nu_diss =
      0.9 * (0.25 * 1.0 + Logistic(1.4)) + 0.25 * (1 + std::tanh(1.15)) / (1 - Logistic(1.9)) * 0.6 - 1;
  EXPECT_NEAR(c.iss_residual, nu_iss, 1e-14);
  EXPECT_NEAR(c.delta_iss_residual, nu_diss, 1e-13);
  EXPECT_TRUE(c.iss);         // 0.9·0.80 − 1 = −0.27
  EXPECT_FALSE(c.delta_iss);  // 0.9·1.05 + 0.25·1.82·0.6/0.13 − 1 = +1.04

  // u_max scales the W column only; the U norms do not depend on it.
  const GruCertificate c3 = CertifyGru(m, 3.0);
  EXPECT_EQ(c3.u_max, 3.0);
  EXPECT_NEAR(c3.bounds.sigma_f, Logistic(3.3), 1e-15);
  EXPECT_EQ(c3.bounds.norm_U_r, b.norm_U_r);
  const GruCertificate c3_ref = CertifyGruBounds(ComputeGruBounds(m, 3.0), 3.0);
  EXPECT_EQ(c3.delta_iss_residual, c3_ref.delta_iss_residual);
  EXPECT_EQ(c3.iss_residual, c3_ref.iss_residual);
}

TEST(GruCertificateBounds, UpdateGateConventionDoesNotChangeTheCertificate) {
  // ‖[−W −U −b]‖∞ = ‖[W U b]‖∞ (docs/models.md#gru-convention): bit for bit.
  Rng rng(31, 0);
  for (int t = 0; t < 20; ++t) {
    const GruModel m = RandomGru(rng, 5, 2, 1, 1.0);
    const GruCertificate a = CertifyGru(m), s = CertifyGru(SwapUpdateConvention(m));
    EXPECT_EQ(a.bounds.sigma_z, s.bounds.sigma_z);
    EXPECT_EQ(a.bounds.one_minus_sigma_z, s.bounds.one_minus_sigma_z);
    EXPECT_EQ(a.bounds.norm_U_z, s.bounds.norm_U_z);
    EXPECT_EQ(a.iss_residual, s.iss_residual);
    EXPECT_EQ(a.delta_iss_residual, s.delta_iss_residual);
  }
}

TEST(GruCertificateBounds, BoundsGivenByHand) {
  GruBounds b;
  b.sigma_z = 0.6;
  b.sigma_f = 0.7;
  b.phi_r = 0.8;
  b.norm_U_z = 0.2;
  b.norm_U_f = 0.4;
  b.norm_U_r = 0.5;
  // one_minus_sigma_z < 0: 1 − σ̄_z is used.
  GruCertificate c = CertifyGruBounds(b);
  EXPECT_NEAR(c.iss_residual, 0.5 * 0.7 - 1, 1e-15);
  EXPECT_NEAR(c.delta_iss_residual, 0.5 * (0.1 + 0.7) + 0.25 * 1.8 / 0.4 * 0.2 - 1, 1e-15);  // −0.375
  EXPECT_TRUE(c.iss);
  EXPECT_TRUE(c.delta_iss);
  b.one_minus_sigma_z = 0.1;  // taken as given
  c = CertifyGruBounds(b);
  EXPECT_NEAR(c.delta_iss_residual, 0.5 * (0.1 + 0.7) + 0.25 * 1.8 / 0.1 * 0.2 - 1, 1e-15);  // +0.3
  EXPECT_FALSE(c.delta_iss);
  // The minimal GRU without the reset gate: f ≡ 1, σ̄_f = 1, U_f = 0 (docs/models.md#gru-certificate).
  b.sigma_f = 1.0;
  b.norm_U_f = 0.0;
  c = CertifyGruBounds(b);
  EXPECT_NEAR(c.iss_residual, 0.5 - 1, 1e-15);
}

// ---- The authors' published GRU (docs/models.md#gru-anchors) ---------------------------------------

// A JSON matrix [[row], …] (or a vector [v, …] as one column).
MatrixXd JsonMatrix(const nlohmann::json& j) {
  if (!j.front().is_array()) {
    VectorXd v(static_cast<Eigen::Index>(j.size()));
    for (std::size_t i = 0; i < j.size(); ++i) v[static_cast<Eigen::Index>(i)] = j[i].get<double>();
    return v;
  }
  MatrixXd m(static_cast<Eigen::Index>(j.size()), static_cast<Eigen::Index>(j.front().size()));
  for (Eigen::Index r = 0; r < m.rows(); ++r)
    for (Eigen::Index c = 0; c < m.cols(); ++c) m(r, c) = j[r][c].get<double>();
  return m;
}

TEST(GruCertificateAuthorsGru, BoundsAndResidualsOfThePublishedNetwork) {
  ISSMPC_REQUIRE_SHARED_DATA(path, "gru_ph10s_authors.json");
  std::ifstream in(path);
  const nlohmann::json file = nlohmann::json::parse(in);
  const nlohmann::json& net = file.begin().value();
  const MatrixXd Ur = JsonMatrix(net["Ur"]);
  const int nx = static_cast<int>(Ur.rows());
  const int nu = static_cast<int>(JsonMatrix(net["Wr"]).cols());
  const int ny = static_cast<int>(JsonMatrix(net["C"]).rows());
  ASSERT_EQ(nx, 8);
  GruModel m(nx, nu, ny);
  // Its convention is x⁺ = (1 − z)∘x + z∘r: map it by z → 1 − z, i.e. negate W_z, U_z, b_z.
  const char* names[3] = {"z", "f", "r"};
  for (int g = 0; g < 3; ++g) {
    const auto gate = static_cast<GruGate>(g);
    const double sign = gate == kGruGateZ ? -1.0 : 1.0;
    m.Wg(gate) = sign * JsonMatrix(net[std::string("W") + names[g]]);
    m.Ug(gate) = sign * JsonMatrix(net[std::string("U") + names[g]]);
    m.bg(gate) = sign * JsonMatrix(net[std::string("b") + names[g]]);
  }
  m.C = JsonMatrix(net["C"]);
  m.b_y = JsonMatrix(net["c"]);

  const GruCertificate c = CertifyGru(m);
  const auto rel = [](double v, double ref) { return std::abs(v - ref) / std::abs(ref); };
  // The figures published with the authors' GRU (docs/models.md#gru-anchors), relative 1e-9.
  EXPECT_LT(rel(c.bounds.sigma_f, 0.9990687982327698), 1e-9);
  EXPECT_LT(rel(c.bounds.sigma_z, 0.9998799101204073), 1e-9);
  EXPECT_LT(rel(c.bounds.phi_r, 0.9999977747252851), 1e-9);
  EXPECT_LT(rel(c.bounds.norm_U_r, 5.531331546604633), 1e-9);
  EXPECT_LT(rel(c.bounds.norm_U_f, 4.631436693482101), 1e-9);
  EXPECT_LT(rel(c.bounds.norm_U_z, 7.2634665332734585), 1e-9);
  EXPECT_LT(rel(c.iss_residual, 4.5261807608933), 1e-9);
  // ν_δISS ∝ 1/(1 − σ̄_z) with 1 − σ̄_z ≈ 1.2·10⁻⁴: the published figure used 1 − σ̄_z, this one σ(−s_z);
  // they agree to about 1e-12.
  EXPECT_LT(rel(c.delta_iss_residual, 30252.689924004706), 1e-9);
  EXPECT_FALSE(c.iss);
  EXPECT_FALSE(c.delta_iss);
  // Its own convention gives the same bounds.
  EXPECT_EQ(CertifyGru(SwapUpdateConvention(m)).delta_iss_residual, c.delta_iss_residual);
  double nu_iss = 0, nu_diss = 0;
  GruResidualGradients(m, 1.0, &nu_iss, &nu_diss, nullptr, nullptr);
  EXPECT_EQ(nu_iss, c.iss_residual);
  EXPECT_EQ(nu_diss, c.delta_iss_residual);
  std::printf("[ gru cert ] authors' GRU: nu_ISS = %.10g, nu_dISS = %.10g\n", c.iss_residual, c.delta_iss_residual);
}

// ---- What the δISS condition stands for ------------------------------------------------------------

// With x₁, x₂ in the unit box and the same u (|u| ≤ u_max): |Δz| ≤ ¼‖U_z‖∞‖Δx‖∞, |Δf| ≤ ¼‖U_f‖∞‖Δx‖∞,
// ‖Δr‖∞ ≤ a‖Δx‖∞ with a = ‖U_r‖∞(¼‖U_f‖∞ + σ̄_f), |x₂ − r₂| ≤ 1 + φ̄_r, z ≤ σ̄_z, hence
// ‖Δx⁺‖∞ ≤ λ‖Δx‖∞, λ = max(a, σ̄_z + (1 − σ̄_z)a) + ¼(1 + φ̄_r)‖U_z‖∞; and ν_δISS < 0 ⇔ a < 1 and
// λ = 1 + (1 − σ̄_z)ν_δISS < 1 (docs/models.md#gru-certificate).
TEST(GruCertificateMeaning, OneStepContractionInvariantBoxAndCorollary) {
  Rng rng(2025, 3);
  int certified = 0, uncertified = 0;
  for (int t = 0; t < 300; ++t) {
    const int nx = static_cast<int>(rng.UniformInt(1, 6)), nu = static_cast<int>(rng.UniformInt(1, 2));
    const double scale = std::exp(rng.Uniform(std::log(0.05), std::log(2.0)));
    const double u_max = rng.Uniform() < 0.7 ? 1.0 : rng.Uniform(0.3, 2.0);
    const GruModel m = RandomGru(rng, nx, nu, 1, scale);
    const GruCertificate c = CertifyGru(m, u_max);
    const GruBounds& b = c.bounds;
    const double a = b.norm_U_r * (0.25 * b.norm_U_f + b.sigma_f);
    const double lambda = std::max(a, b.sigma_z + (1 - b.sigma_z) * a) + 0.25 * (1 + b.phi_r) * b.norm_U_z;
    EXPECT_GE(c.delta_iss_residual, c.iss_residual);  // δISS condition ⇒ ISS condition
    if (c.delta_iss) {
      ASSERT_NEAR(lambda, 1 + b.one_minus_sigma_z * c.delta_iss_residual, 1e-12);
      ASSERT_LT(lambda, 1.0);
    }
    (c.delta_iss ? certified : uncertified)++;
    for (int k = 0; k < 20; ++k) {
      VectorXd x1(nx), x2(nx), u(nu);
      for (int i = 0; i < nx; ++i) x1[i] = rng.Uniform(-1, 1), x2[i] = rng.Uniform(-1, 1);
      for (int i = 0; i < nu; ++i) u[i] = rng.Uniform(-u_max, u_max);
      const VectorXd y1 = ReferenceStep(m, x1, u), y2 = ReferenceStep(m, x2, u);
      ASSERT_LE(y1.lpNorm<Eigen::Infinity>(), 1.0);  // the unit box is invariant
      ASSERT_LE((y1 - y2).lpNorm<Eigen::Infinity>(), lambda * (x1 - x2).lpNorm<Eigen::Infinity>() * (1 + 1e-12))
          << "network " << t;
    }
  }
  std::printf("[ gru cert ] 300 networks: %d delta-ISS certified, %d not\n", certified, uncertified);
  EXPECT_GT(certified, 30);
  EXPECT_GT(uncertified, 30);
}

// ---- Gradients ---------------------------------------------------------------------------------------

// Gap between the largest and the second largest row sum of |a| (∞ for one row), and the smallest |a_jk|.
double RowGap(const MatrixXd& a) {
  VectorXd rows = a.cwiseAbs().rowwise().sum();
  if (rows.size() < 2) return std::numeric_limits<double>::infinity();
  std::sort(rows.data(), rows.data() + rows.size());
  return rows[rows.size() - 1] - rows[rows.size() - 2];
}

// True if no ∞-norm of the certificate is within `margin` of a kink (a tie of rows or a zero entry).
bool AwayFromKinks(const GruModel& m, double u_max, double margin) {
  if (m.W.cwiseAbs().minCoeff() < margin || m.U.cwiseAbs().minCoeff() < margin || m.b.cwiseAbs().minCoeff() < margin)
    return false;
  for (int g = 0; g < 3; ++g) {
    const auto gate = static_cast<GruGate>(g);
    MatrixXd block(m.nx(), m.nu() + m.nx() + 1);
    block << m.Wg(gate) * u_max, m.Ug(gate), m.bg(gate);
    if (RowGap(block) < margin || RowGap(m.Ug(gate)) < margin) return false;
  }
  return true;
}

// Central differences of (ν_ISS, ν_δISS) as computed by `eval` against the analytic gradients.
template <class Eval>
void ExpectGradientsMatchDifferences(const GruModel& m, const Eval& eval, const VectorXd& g_iss, const VectorXd& g_diss,
                                     const std::string& what) {
  const VectorXd theta = ParamsOf(m);
  ASSERT_EQ(g_iss.size(), theta.size());
  ASSERT_EQ(g_diss.size(), theta.size());
  const double h = 1e-6;
  double nu_iss = 0, nu_diss = 0;
  eval(m, &nu_iss, &nu_diss);
  // Rounding of the differences: about 1e-16·|ν|/h (ν_δISS reaches 10⁶ for the larger weights).
  const double round_iss = 1e-15 * (1 + std::abs(nu_iss)) / h, round_diss = 1e-15 * (1 + std::abs(nu_diss)) / h;
  GruModel mp = m;
  for (int i = 0; i < theta.size(); ++i) {
    VectorXd tp = theta, tm = theta;
    tp[i] += h;
    tm[i] -= h;
    double ip = 0, dp = 0, im = 0, dm = 0;
    SetParamsOf(&mp, tp);
    eval(mp, &ip, &dp);
    SetParamsOf(&mp, tm);
    eval(mp, &im, &dm);
    EXPECT_NEAR(g_iss[i], (ip - im) / (2 * h), 1e-7 * (1 + std::abs(g_iss[i])) + round_iss)
        << what << ", θ[" << i << "]";
    EXPECT_NEAR(g_diss[i], (dp - dm) / (2 * h), 1e-6 * (1 + std::abs(g_diss[i])) + round_diss)
        << what << ", θ[" << i << "]";
  }
  // C and b_y do not enter the certificate.
  for (int i = m.offset_C(); i < theta.size(); ++i) {
    EXPECT_EQ(g_iss[i], 0.0);
    EXPECT_EQ(g_diss[i], 0.0);
  }
}

TEST(GruCertificateGradients, ExactGradientsMatchFiniteDifferencesAwayFromTies) {
  Rng rng(77, 0);
  int checked = 0;
  for (int t = 0; t < 12; ++t) {
    const double u_max = t % 3 == 0 ? 1.7 : 1.0;
    const GruModel m = RandomGru(rng, 1 + t % 5, 1 + t % 2, 1 + t % 2, t % 4 == 0 ? 2.0 : 0.6);
    if (!AwayFromKinks(m, u_max, 1e-4)) continue;
    double nu_iss = 0, nu_diss = 0;
    VectorXd g_iss, g_diss;
    GruResidualGradients(m, u_max, &nu_iss, &nu_diss, &g_iss, &g_diss);
    const GruCertificate c = CertifyGru(m, u_max);
    EXPECT_EQ(nu_iss, c.iss_residual);
    EXPECT_EQ(nu_diss, c.delta_iss_residual);
    ExpectGradientsMatchDifferences(
        m,
        [u_max](const GruModel& mm, double* a, double* b) { GruResidualGradients(mm, u_max, a, b, nullptr, nullptr); },
        g_iss, g_diss, "network " + std::to_string(t));
    ++checked;
  }
  EXPECT_GE(checked, 8);
}

TEST(GruCertificateGradients, SmoothGradientsMatchFiniteDifferences) {
  Rng rng(78, 0);
  for (int t = 0; t < 8; ++t) {
    const double u_max = t % 3 == 0 ? 1.7 : 1.0;
    const double delta = t % 2 == 0 ? 0.05 : 0.3;
    const GruModel m = RandomGru(rng, 1 + t % 5, 1 + t % 2, 1, t % 4 == 0 ? 2.0 : 0.6);
    double nu_iss = 0, nu_diss = 0;
    VectorXd g_iss, g_diss;
    SmoothGruResidualGradients(m, u_max, delta, &nu_iss, &nu_diss, &g_iss, &g_diss);
    ExpectGradientsMatchDifferences(
        m,
        [u_max, delta](const GruModel& mm, double* a, double* b) {
          SmoothGruResidualGradients(mm, u_max, delta, a, b, nullptr, nullptr);
        },
        g_iss, g_diss, "network " + std::to_string(t) + ", smoothing " + std::to_string(delta));
  }
}

TEST(GruCertificateGradients, SmoothResidualsAreUpperBoundsThatTendToTheExactOnes) {
  Rng rng(79, 0);
  for (int t = 0; t < 200; ++t) {
    const int nx = static_cast<int>(rng.UniformInt(1, 8)), nu = static_cast<int>(rng.UniformInt(1, 2));
    const double scale = std::exp(rng.Uniform(std::log(0.05), std::log(4.0)));
    const double u_max = rng.Uniform() < 0.7 ? 1.0 : rng.Uniform(0.3, 2.0);
    GruModel m = RandomGru(rng, nx, nu, 1, scale);
    if (t % 10 == 0) m.U.row(0).setZero();  // zero entries and ties: the kinks the smoothing removes
    if (t % 10 == 1) m.Ug(kGruGateR).row(nx - 1) = m.Ug(kGruGateR).row(0);
    double e_iss = 0, e_diss = 0;
    VectorXd ge_iss, ge_diss;
    GruResidualGradients(m, u_max, &e_iss, &e_diss, &ge_iss, &ge_diss);
    // First-order size of ν̃ − ν: every smoothed norm exceeds the exact one by at most δ·excess
    // (gru_certificate.h), and slope_sum bounds the sum of ∂ν/∂(norm) over the six norms.
    const GruBounds bd = ComputeGruBounds(m, u_max);
    const double excess = nu + nx + 1 + std::log(static_cast<double>(nx));
    const double ez = 1 + std::exp(GruGateInfNorm(m, kGruGateZ, u_max));  // 1/(1 − σ̄_z)
    const double slope_sum =
        ez * (0.5 * bd.norm_U_z + 0.5) + 0.5 * bd.norm_U_r + 0.25 * bd.norm_U_f + 1 + std::abs(e_diss);
    double prev_iss = std::numeric_limits<double>::infinity(), prev_diss = prev_iss;
    for (const double delta : {1.0, 0.1, 1e-3, 1e-6, 1e-9, 1e-300}) {
      double s_iss = 0, s_diss = 0;
      SmoothGruResidualGradients(m, u_max, delta, &s_iss, &s_diss, nullptr, nullptr);
      ASSERT_GE(s_iss, e_iss) << "network " << t << ", δ = " << delta;
      ASSERT_GE(s_diss, e_diss) << "network " << t << ", δ = " << delta;
      // Decreasing with δ (√(a² + δ²) and δ·log Σ exp(·/δ) both grow with δ), up to rounding.
      ASSERT_LE(s_iss, prev_iss + 1e-15 * (1 + std::abs(prev_iss)));
      ASSERT_LE(s_diss, prev_diss + 1e-15 * (1 + std::abs(prev_diss)));
      prev_iss = s_iss;
      prev_diss = s_diss;
      if (delta <= 1e-6) {
        const double tol = 2 * delta * excess * slope_sum;
        ASSERT_NEAR(s_iss, e_iss, tol + 1e-14 * (1 + std::abs(e_iss))) << "network " << t << ", δ = " << delta;
        ASSERT_NEAR(s_diss, e_diss, tol + 1e-13 * (1 + std::abs(e_diss))) << "network " << t << ", δ = " << delta;
      }
    }
    // δ = 0 is the exact residual and its subgradient, bit for bit.
    double z_iss = 0, z_diss = 0;
    VectorXd gz_iss, gz_diss;
    SmoothGruResidualGradients(m, u_max, 0.0, &z_iss, &z_diss, &gz_iss, &gz_diss);
    ASSERT_EQ(z_iss, e_iss);
    ASSERT_EQ(z_diss, e_diss);
    ASSERT_EQ(gz_iss, ge_iss);
    ASSERT_EQ(gz_diss, ge_diss);
  }
}

// ---- Large gate arguments and extreme weights ------------------------------------------------------

TEST(GruCertificateExtremes, UpdateGateNearOneStaysFiniteAndExact) {
  GruModel m = HandMadeGru();
  m.bg(kGruGateZ) << 60.0, -0.5;  // s_z = 60.9: σ̄_z rounds to 1, 1 − σ̄_z = σ(−s_z) ≈ 3.9e-27
  const GruCertificate c = CertifyGru(m);
  EXPECT_EQ(c.bounds.sigma_z, 1.0);
  EXPECT_GT(c.bounds.one_minus_sigma_z, 0.0);
  // ν_δISS = ‖U_r‖(¼‖U_f‖ + σ̄_f) + ¼(1 + φ̄_r)(1 + e^{s_z})‖U_z‖ − 1, written independently.
  const double expected = 0.9 * (0.25 + Logistic(1.4)) + 0.25 * (1 + std::tanh(1.15)) * (1 + std::exp(60.9)) * 0.6 - 1;
  EXPECT_NEAR(c.delta_iss_residual, expected, 1e-13 * expected);
  double nu_iss = 0, nu_diss = 0;
  VectorXd g_iss, g_diss;
  GruResidualGradients(m, 1.0, &nu_iss, &nu_diss, &g_iss, &g_diss);
  EXPECT_TRUE(g_diss.allFinite());
  // ∂ν_δISS/∂b_z[0] = ¼(1 + φ̄_r)‖U_z‖ e^{s_z} (the bias is the first row's, positive).
  EXPECT_NEAR(g_diss[m.offset_b() + 0], 0.25 * (1 + std::tanh(1.15)) * 0.6 * std::exp(60.9), 1e-12 * expected);
}

TEST(GruCertificateExtremes, NothingIsNaNForFiniteWeights) {
  const double big = std::numeric_limits<double>::max();
  for (int variant = 0; variant < 5; ++variant) {
    GruModel m = HandMadeGru();
    if (variant == 0) m.bg(kGruGateZ) << 800.0, -0.5;  // σ(−s_z) underflows: ν_δISS = +∞
    if (variant == 1) {                                // the same with U_z = 0: the z term is 0
      m.bg(kGruGateZ) << 800.0, -0.5;
      m.Ug(kGruGateZ).setZero();
    }
    if (variant == 2) m.U *= 1e300;             // huge but finite norms
    if (variant == 3) m.W.setConstant(big);     // row sums beyond the double range
    if (variant == 4) m.W.setConstant(1e-300);  // tiny entries
    const GruCertificate c = CertifyGru(m);
    EXPECT_FALSE(std::isnan(c.iss_residual)) << variant;
    EXPECT_FALSE(std::isnan(c.delta_iss_residual)) << variant;
    for (const double delta : {0.0, 1e-300, 1e-3, 1.0}) {
      double nu_iss = 0, nu_diss = 0;
      VectorXd g_iss, g_diss;
      SmoothGruResidualGradients(m, 1.0, delta, &nu_iss, &nu_diss, &g_iss, &g_diss);
      EXPECT_FALSE(std::isnan(nu_iss)) << variant << ", δ = " << delta;
      EXPECT_FALSE(std::isnan(nu_diss)) << variant << ", δ = " << delta;
      EXPECT_TRUE(AllNotNaN(g_iss)) << variant << ", δ = " << delta;
      EXPECT_TRUE(AllNotNaN(g_diss)) << variant << ", δ = " << delta;
      EXPECT_GE(nu_diss, c.delta_iss_residual) << variant << ", δ = " << delta;
    }
    if (variant == 0) EXPECT_EQ(c.delta_iss_residual, std::numeric_limits<double>::infinity());
    if (variant == 1) {
      EXPECT_NEAR(c.delta_iss_residual, 0.9 * (0.25 + Logistic(1.4)) - 1, 1e-15);
      VectorXd g;
      GruResidualGradients(m, 1.0, nullptr, nullptr, nullptr, &g);
      EXPECT_TRUE(g.allFinite());
    }
  }
}

// ---- Argument checks -------------------------------------------------------------------------------

TEST(GruCertificateArguments, BadSmoothingUMaxAndShapesThrow) {
  const GruModel m = HandMadeGru();
  double a = 0, b = 0;
  for (const double delta : {-1e-300, -1.0, std::nan(""), std::numeric_limits<double>::infinity()}) {
    EXPECT_THROW(SmoothGruResidualGradients(m, 1.0, delta, &a, &b, nullptr, nullptr), std::invalid_argument);
  }
  for (const double u_max : {-1.0, std::nan(""), std::numeric_limits<double>::infinity()}) {
    EXPECT_THROW(CertifyGru(m, u_max), std::invalid_argument);
    EXPECT_THROW(GruResidualGradients(m, u_max, &a, &b, nullptr, nullptr), std::invalid_argument);
  }
  EXPECT_THROW(CertifyGru(GruModel()), std::invalid_argument);  // no state
  GruModel wrong = m;
  wrong.U.conservativeResize(wrong.U.rows() - 1, Eigen::NoChange);
  EXPECT_THROW(CertifyGru(wrong), std::invalid_argument);
  EXPECT_THROW(GruGateInfNorm(wrong, kGruGateR), std::invalid_argument);
  // u_max = 0 is allowed (no input), as are null outputs.
  EXPECT_NO_THROW(GruResidualGradients(m, 0.0, nullptr, nullptr, nullptr, nullptr));
  EXPECT_NEAR(CertifyGru(m, 0.0).bounds.sigma_z, Logistic(1.4), 1e-15);  // rows 0.4+1.0 = 1.4, 0.6+0.5 = 1.1
}

}  // namespace
}  // namespace issmpc
