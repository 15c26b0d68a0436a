// Tests of the LSTM of eq. (model:lstm) (framework/src/lstm.cpp): one step against a reference written
// here gate by gate, the step Jacobians, the free-run output convention, and the exact derivatives of
// the sequence evaluator (BPTT gradient, forward-sensitivity Jacobian) against central finite
// differences for every parameter. All seeds are fixed.
#include "issmpc/lstm.h"
#include "issmpc/lstm_sequence.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <stdexcept>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include "issmpc/error.h"
#include "issmpc/rng.h"

namespace issmpc {
namespace {

using Eigen::MatrixXd;
using Eigen::VectorXd;

double RefSigmoid(double v) { return 1.0 / (1.0 + std::exp(-v)); }

VectorXd RefSigmoid(const VectorXd& v) {
  VectorXd r(v.size());
  for (Eigen::Index i = 0; i < v.size(); ++i) r[i] = RefSigmoid(v[i]);
  return r;
}
VectorXd RefTanh(const VectorXd& v) {
  VectorXd r(v.size());
  for (Eigen::Index i = 0; i < v.size(); ++i) r[i] = std::tanh(v[i]);
  return r;
}

// Eq. (model:lstm) as printed, one gate at a time (no stacked buffer, no fused loop).
void ReferenceStep(const LstmModel& m, const VectorXd& x, const VectorXd& xi, const VectorXd& u, VectorXd* x_next,
                   VectorXd* xi_next) {
  const VectorXd f = RefSigmoid(m.Wg(kGateF) * u + m.Ug(kGateF) * xi + m.bg(kGateF));
  const VectorXd i = RefSigmoid(m.Wg(kGateI) * u + m.Ug(kGateI) * xi + m.bg(kGateI));
  const VectorXd o = RefSigmoid(m.Wg(kGateO) * u + m.Ug(kGateO) * xi + m.bg(kGateO));
  const VectorXd c = RefTanh(m.Wg(kGateC) * u + m.Ug(kGateC) * xi + m.bg(kGateC));
  *x_next = f.cwiseProduct(x) + i.cwiseProduct(c);  // eq. (model:lstm_x)
  *xi_next = o.cwiseProduct(RefTanh(*x_next));      // eq. (model:lstm_xi)
}

VectorXd RandomVec(Rng& rng, int n, double lo, double hi) {
  VectorXd v(n);
  for (int i = 0; i < n; ++i) v[i] = rng.Uniform(lo, hi);
  return v;
}
MatrixXd RandomMat(Rng& rng, int r, int c, double lo, double hi) {
  MatrixXd m(r, c);
  for (int j = 0; j < c; ++j)
    for (int i = 0; i < r; ++i) m(i, j) = rng.Uniform(lo, hi);
  return m;
}

// A random network with a nonzero output bias (Random sets b_y = 0).
LstmModel RandomNet(int nx, int nu, int ny, std::uint64_t seed, double scale = -1.0) {
  LstmModel m = LstmModel::Random(nx, nu, ny, seed, scale);
  Rng rng(seed, 77);
  m.b_y = RandomVec(rng, ny, -0.5, 0.5);
  return m;
}

// Max over i of |a_i − b_i| / max(|a_i|, |b_i|, floor), floor = 1e-2·max(‖a‖∞, 1e-8): a relative
// error that judges components far below the vector's own scale against that scale.
double MaxRelErr(const VectorXd& a, const VectorXd& b) {
  const double floor = 1e-2 * std::max(a.cwiseAbs().maxCoeff(), 1e-8);
  double e = 0;
  for (Eigen::Index i = 0; i < a.size(); ++i)
    e = std::max(e, std::abs(a[i] - b[i]) / std::max({std::abs(a[i]), std::abs(b[i]), floor}));
  return e;
}

struct Shape {
  int nx, nu, ny;
};

// ---- Step --------------------------------------------------------------------------------------------

TEST(LstmStep, MatchesReferenceImplementationOfModelLstm) {
  int cases = 0;
  for (int nx : {1, 3, 7, 70}) {  // 70 > the 64-neuron stack buffer of Step: heap path
    for (int nu : {1, 2}) {
      for (int ny : {1, 2}) {
        for (std::uint64_t seed = 1; seed <= 3; ++seed) {
          for (double scale : {0.3, 1.5}) {
            const LstmModel m = RandomNet(nx, nu, ny, 100 * seed + nx, scale);
            Rng rng(seed, nx * 10 + nu);
            for (int rep = 0; rep < 4; ++rep) {
              const VectorXd x = RandomVec(rng, nx, -3, 3), xi = RandomVec(rng, nx, -1, 1),
                             u = RandomVec(rng, nu, -1, 1);
              VectorXd xr, xir;
              ReferenceStep(m, x, xi, u, &xr, &xir);
              VectorXd xn(nx), xin(nx);
              m.Step(x, xi, u, xn, xin);
              for (int j = 0; j < nx; ++j) {
                ASSERT_NEAR(xn[j], xr[j], 1e-14 * (1 + std::abs(xr[j]))) << "nx=" << nx << " j=" << j;
                ASSERT_NEAR(xin[j], xir[j], 1e-14) << "nx=" << nx << " j=" << j;
              }
              // Aliasing in/out: Step(x, ξ, u, x, ξ).
              VectorXd xa = x, xia = xi;
              m.Step(xa, xia, u, xa, xia);
              EXPECT_EQ(xa, xn);
              EXPECT_EQ(xia, xin);
              // StepState on χ = [x; ξ], separate and aliased output.
              VectorXd chi(2 * nx), chi_next(2 * nx);
              chi << x, xi;
              m.StepState(chi, u, chi_next);
              EXPECT_EQ(chi_next.head(nx), xn);
              EXPECT_EQ(chi_next.tail(nx), xin);
              m.StepState(chi, u, chi);
              EXPECT_EQ(chi, chi_next);
              ++cases;
            }
          }
        }
      }
    }
  }
  EXPECT_EQ(cases, 4 * 2 * 2 * 3 * 2 * 4);
}

TEST(LstmStep, OutputIsAffineInXi) {
  const LstmModel m = RandomNet(3, 1, 2, 5);
  const VectorXd xi = (VectorXd(3) << 0.2, -0.7, 0.4).finished();
  VectorXd y(2);
  m.Output(xi, y);
  const VectorXd y_ref = m.C * xi + m.b_y;  // eq. (model:lstm_output)
  EXPECT_NEAR((y - y_ref).norm(), 0.0, 1e-15);
}

TEST(LstmStep, ConstructorRejectsEmptyDimensions) {
  EXPECT_THROW(LstmModel(0, 1, 1), std::invalid_argument);  // API misuse, not user input
  EXPECT_THROW(LstmModel(1, 0, 1), std::invalid_argument);
  try {
    LstmModel m(3, 1, 0);
    FAIL() << "n_y = 0 accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("n_y = 0"), std::string::npos) << e.what();
  }
}

TEST(LstmStepJacobians, MatchCentralFiniteDifferences) {
  double worst = 0;
  for (int nx : {1, 3, 7}) {
    for (int nu : {1, 2}) {
      for (std::uint64_t seed = 1; seed <= 3; ++seed) {
        const LstmModel m = RandomNet(nx, nu, 1, 200 + seed * 7 + nx, 1.2);
        Rng rng(seed, 300 + nx);
        VectorXd chi(2 * nx);
        chi << RandomVec(rng, nx, -2, 2), RandomVec(rng, nx, -1, 1);
        const VectorXd u = RandomVec(rng, nu, -1, 1);
        VectorXd chi_next(2 * nx), chi_step(2 * nx);
        MatrixXd d_chi(2 * nx, 2 * nx), d_u(2 * nx, nu);
        m.StepJacobians(chi, u, chi_next, d_chi, d_u);
        m.StepState(chi, u, chi_step);
        EXPECT_NEAR((chi_next - chi_step).cwiseAbs().maxCoeff(), 0.0, 1e-15);
        const double h = 1e-6;
        for (int c = 0; c < 2 * nx; ++c) {
          VectorXd cp = chi, cm = chi, fp(2 * nx), fm(2 * nx);
          cp[c] += h;
          cm[c] -= h;
          m.StepState(cp, u, fp);
          m.StepState(cm, u, fm);
          const VectorXd fd = (fp - fm) / (2 * h);
          const double e = MaxRelErr(d_chi.col(c), fd);
          worst = std::max(worst, e);
          EXPECT_LT(e, 1e-6) << "d chi+/d chi, column " << c << ", nx=" << nx;
          EXPECT_LT((d_chi.col(c) - fd).cwiseAbs().maxCoeff(), 1e-8);
        }
        for (int c = 0; c < nu; ++c) {
          VectorXd up = u, um = u, fp(2 * nx), fm(2 * nx);
          up[c] += h;
          um[c] -= h;
          m.StepState(chi, up, fp);
          m.StepState(chi, um, fm);
          const VectorXd fd = (fp - fm) / (2 * h);
          const double e = MaxRelErr(d_u.col(c), fd);
          worst = std::max(worst, e);
          EXPECT_LT(e, 1e-6) << "d chi+/d u, column " << c << ", nx=" << nx;
          EXPECT_LT((d_u.col(c) - fd).cwiseAbs().maxCoeff(), 1e-8);
        }
      }
    }
  }
  std::printf("[ fd ] StepJacobians: worst relative error %.2e\n", worst);
}

// ---- Simulate ----------------------------------------------------------------------------------------

TEST(LstmSimulate, OutputIsReadFromXiBeforeTheInputIsApplied) {
  const int nx = 3, nu = 2, ny = 2, T = 12;
  const LstmModel m = RandomNet(nx, nu, ny, 9, 1.0);
  Rng rng(9, 1);
  const MatrixXd u = RandomMat(rng, T, nu, -1, 1);
  const VectorXd x0 = RandomVec(rng, nx, -1, 1), xi0 = RandomVec(rng, nx, -0.9, 0.9);
  const MatrixXd y = m.Simulate(u, x0, xi0);
  ASSERT_EQ(y.rows(), T);
  ASSERT_EQ(y.cols(), ny);
  // y(0) = C ξ0 + b_y: no direct feedthrough of u(0).
  const VectorXd y0 = m.C * xi0 + m.b_y;
  EXPECT_NEAR((y.row(0).transpose() - y0).norm(), 0.0, 1e-15);
  // One step by hand: ξ(1) from (x0, ξ0, u(0)), y(1) = C ξ(1) + b_y.
  VectorXd x1, xi1;
  ReferenceStep(m, x0, xi0, u.row(0).transpose(), &x1, &xi1);
  EXPECT_NEAR((y.row(1).transpose() - (m.C * xi1 + m.b_y)).norm(), 0.0, 1e-14);
  // The whole run against the reference.
  VectorXd x = x0, xi = xi0;
  for (int k = 0; k < T; ++k) {
    EXPECT_NEAR((y.row(k).transpose() - (m.C * xi + m.b_y)).norm(), 0.0, 1e-13) << "k=" << k;
    VectorXd xn, xin;
    ReferenceStep(m, x, xi, u.row(k).transpose(), &xn, &xin);
    x = xn;
    xi = xin;
  }
  // u(T−1) is never seen by the outputs; u(k) first shows in y(k+1).
  MatrixXd u2 = u;
  u2.row(T - 1).setConstant(0.77);
  EXPECT_EQ(m.Simulate(u2, x0, xi0), y);
  u2 = u;
  u2(4, 0) += 0.5;
  const MatrixXd y2 = m.Simulate(u2, x0, xi0);
  EXPECT_EQ(y2.topRows(5), y.topRows(5));
  EXPECT_GT((y2.row(5) - y.row(5)).norm(), 1e-6);
}

// ---- Sequence evaluator ------------------------------------------------------------------------------

struct SeqCase {
  LstmModel model;
  MatrixXd u, y_target;
  VectorXd x0, xi0;
  int washout;
};

SeqCase MakeCase(Shape s, int T, int washout, std::uint64_t seed, double scale = 1.0) {
  SeqCase c;
  c.model = RandomNet(s.nx, s.nu, s.ny, seed, scale);
  Rng rng(seed, 4242);
  c.u = RandomMat(rng, T, s.nu, -1, 1);
  c.y_target = RandomMat(rng, T, s.ny, -1, 1);
  c.x0 = RandomVec(rng, s.nx, -1.5, 1.5);  // nonzero initial state
  c.xi0 = RandomVec(rng, s.nx, -0.8, 0.8);
  c.washout = washout;
  return c;
}

double DirectMse(const SeqCase& c, const LstmModel& m) {
  const MatrixXd y = m.Simulate(c.u, c.x0, c.xi0);
  const int T = static_cast<int>(c.u.rows());
  double s = 0;
  for (int k = c.washout; k < T; ++k) s += (y.row(k) - c.y_target.row(k)).squaredNorm();
  return s / (m.ny() * (T - c.washout));
}

TEST(LstmSequenceEvaluator, MseValueMatchesDirectComputation) {
  for (Shape s : {Shape{1, 1, 1}, Shape{3, 2, 2}, Shape{7, 1, 2}}) {
    for (int washout : {0, 4}) {
      const SeqCase c = MakeCase(s, 30, washout, 11 + s.nx);
      LstmSequenceEvaluator ev;
      const double mse = ev.Mse(c.model, c.u, c.y_target, c.washout, c.x0, c.xi0, nullptr);
      EXPECT_NEAR(mse, DirectMse(c, c.model), 1e-14 * (1 + mse)) << "nx=" << s.nx << " washout=" << washout;
    }
  }
}

// ∂MSE/∂θ by BPTT against central differences of the value, for every parameter.
double CheckMseGradientAllParams(const SeqCase& c, double tol) {
  LstmSequenceEvaluator ev;
  const int P = c.model.num_params();
  VectorXd g = VectorXd::Zero(P);
  ev.Mse(c.model, c.u, c.y_target, c.washout, c.x0, c.xi0, &g);
  const VectorXd theta = c.model.params();
  VectorXd fd(P);
  LstmModel mp = c.model;
  for (int p = 0; p < P; ++p) {
    const double h = 1e-5 * std::max(1.0, std::abs(theta[p]));
    VectorXd t = theta;
    t[p] = theta[p] + h;
    mp.SetParams(t.data());
    const double lp = ev.Mse(mp, c.u, c.y_target, c.washout, c.x0, c.xi0, nullptr);
    t[p] = theta[p] - h;
    mp.SetParams(t.data());
    const double lm = ev.Mse(mp, c.u, c.y_target, c.washout, c.x0, c.xi0, nullptr);
    fd[p] = (lp - lm) / (2 * h);
  }
  const double e = MaxRelErr(g, fd);
  EXPECT_LT(e, tol) << "nx=" << c.model.nx() << " nu=" << c.model.nu() << " ny=" << c.model.ny();
  // Every block of θ is exercised: W, U, b, C, b_y all get nonzero gradients.
  for (int off : {c.model.offset_W(), c.model.offset_U(), c.model.offset_b(), c.model.offset_C(), c.model.offset_by()})
    EXPECT_GT(std::abs(g[off]) + std::abs(g[off + 1 < P ? off + 1 : off]), 0.0) << "offset " << off;
  return e;
}

TEST(LstmSequenceEvaluator, MseGradientMatchesFiniteDifferencesForEveryParameter) {
  const auto t0 = std::chrono::steady_clock::now();
  double worst = 0;
  int params_checked = 0;
  // (n_x, n_u, n_y), T, washout, seed: washout > 0, nonzero initial state, n_y = 2 included.
  struct Cfg {
    Shape s;
    int T, washout;
    std::uint64_t seed;
  };
  for (const Cfg& cfg : {Cfg{{1, 1, 1}, 15, 0, 21}, Cfg{{3, 1, 1}, 25, 5, 22}, Cfg{{3, 2, 2}, 25, 3, 23},
                         Cfg{{7, 1, 2}, 20, 4, 24}, Cfg{{7, 2, 1}, 20, 0, 25}}) {
    const SeqCase c = MakeCase(cfg.s, cfg.T, cfg.washout, cfg.seed, 1.2);
    worst = std::max(worst, CheckMseGradientAllParams(c, 1e-6));
    params_checked += c.model.num_params();
  }
  const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  std::printf("[ fd ] Mse gradient: %d parameters, worst relative error %.2e (%.3f s)\n", params_checked, worst, secs);
}

TEST(LstmSequenceEvaluator, MseGradientIsAddedToTheGivenVector) {
  const SeqCase c = MakeCase({3, 2, 2}, 20, 2, 31);
  const int P = c.model.num_params();
  LstmSequenceEvaluator ev;
  VectorXd g0 = VectorXd::Zero(P);
  const double l0 = ev.Mse(c.model, c.u, c.y_target, c.washout, c.x0, c.xi0, &g0);
  Rng rng(31, 5);
  const VectorXd base = RandomVec(rng, P, -3, 3);
  VectorXd g = base;
  const double l1 = ev.Mse(c.model, c.u, c.y_target, c.washout, c.x0, c.xi0, &g);
  EXPECT_EQ(l0, l1);
  EXPECT_NEAR((g - (base + g0)).cwiseAbs().maxCoeff(), 0.0, 1e-14);
  // Two calls accumulate twice.
  ev.Mse(c.model, c.u, c.y_target, c.washout, c.x0, c.xi0, &g);
  EXPECT_NEAR((g - (base + 2 * g0)).cwiseAbs().maxCoeff(), 0.0, 1e-14);
}

TEST(LstmSequenceEvaluator, ReusedStorageGivesTheSameResultsAsAFreshEvaluator) {
  const SeqCase long_case = MakeCase({3, 2, 2}, 80, 5, 41);
  const SeqCase short_case = MakeCase({3, 2, 2}, 12, 2, 42);
  const SeqCase other_dims = MakeCase({7, 1, 1}, 9, 1, 43);
  LstmSequenceEvaluator reused;
  auto mse_and_grad = [](LstmSequenceEvaluator& ev, const SeqCase& c, VectorXd* g) {
    g->setZero(c.model.num_params());
    return ev.Mse(c.model, c.u, c.y_target, c.washout, c.x0, c.xi0, g);
  };
  auto residuals = [](LstmSequenceEvaluator& ev, const SeqCase& c, VectorXd* r, MatrixXd* J_row_major) {
    const int rows = (static_cast<int>(c.u.rows()) - c.washout) * c.model.ny();
    r->resize(rows);
    J_row_major->resize(c.model.num_params(), rows);  // column-major P × rows = row-major rows × P
    ev.Residuals(c.model, c.u, c.y_target, c.washout, c.x0, c.xi0, r->data(), J_row_major->data());
  };
  VectorXd g;
  VectorXd r;
  MatrixXd J;
  mse_and_grad(reused, long_case, &g);
  residuals(reused, long_case, &r, &J);
  for (const SeqCase* c : {&short_case, &other_dims, &short_case, &long_case}) {
    VectorXd g_reused, g_fresh, r_reused, r_fresh;
    MatrixXd J_reused, J_fresh;
    LstmSequenceEvaluator fresh;
    const double l_reused = mse_and_grad(reused, *c, &g_reused);
    const double l_fresh = mse_and_grad(fresh, *c, &g_fresh);
    EXPECT_EQ(l_reused, l_fresh);
    EXPECT_EQ(g_reused, g_fresh);
    residuals(reused, *c, &r_reused, &J_reused);
    LstmSequenceEvaluator fresh2;
    residuals(fresh2, *c, &r_fresh, &J_fresh);
    EXPECT_EQ(r_reused, r_fresh);
    EXPECT_EQ(J_reused, J_fresh);
  }
}

TEST(LstmSequenceEvaluator, ResidualsAndJacobianMatchSimulationAndFiniteDifferences) {
  const auto t0 = std::chrono::steady_clock::now();
  double worst_jac = 0, worst_consistency = 0;
  struct Cfg {
    Shape s;
    int T, washout;
    std::uint64_t seed;
  };
  for (const Cfg& cfg : {Cfg{{1, 1, 1}, 12, 0, 51}, Cfg{{3, 2, 2}, 20, 4, 52}, Cfg{{7, 1, 2}, 16, 3, 53}}) {
    const SeqCase c = MakeCase(cfg.s, cfg.T, cfg.washout, cfg.seed, 1.2);
    const LstmModel& m = c.model;
    const int P = m.num_params(), ny = m.ny(), rows = (cfg.T - cfg.washout) * ny;
    LstmSequenceEvaluator ev;
    VectorXd r(rows);
    MatrixXd Jt(P, rows);  // Jt.data() is the row-major rows × P Jacobian
    ev.Residuals(m, c.u, c.y_target, c.washout, c.x0, c.xi0, r.data(), Jt.data());
    const MatrixXd J = Jt.transpose();
    // e(k) = y(k) − y_target(k) for k ≥ washout, n_y per sample.
    const MatrixXd y = m.Simulate(c.u, c.x0, c.xi0);
    for (int k = cfg.washout; k < cfg.T; ++k)
      for (int o = 0; o < ny; ++o)
        EXPECT_NEAR(r[(k - cfg.washout) * ny + o], y(k, o) - c.y_target(k, o), 1e-14) << "k=" << k << " o=" << o;
    // Without a Jacobian the residuals are the same.
    VectorXd r_only(rows);
    ev.Residuals(m, c.u, c.y_target, c.washout, c.x0, c.xi0, r_only.data(), nullptr);
    EXPECT_EQ(r_only, r);
    // Every column of the Jacobian against central differences of the residuals.
    const VectorXd theta = m.params();
    LstmModel mp = m;
    VectorXd rp(rows), rm(rows);
    for (int p = 0; p < P; ++p) {
      const double h = 1e-5 * std::max(1.0, std::abs(theta[p]));
      VectorXd t = theta;
      t[p] = theta[p] + h;
      mp.SetParams(t.data());
      ev.Residuals(mp, c.u, c.y_target, c.washout, c.x0, c.xi0, rp.data(), nullptr);
      t[p] = theta[p] - h;
      mp.SetParams(t.data());
      ev.Residuals(mp, c.u, c.y_target, c.washout, c.x0, c.xi0, rm.data(), nullptr);
      const VectorXd fd = (rp - rm) / (2 * h);
      const VectorXd col = J.col(p);
      const double e = (col - fd).cwiseAbs().maxCoeff() / std::max(1.0, col.cwiseAbs().maxCoeff());
      worst_jac = std::max(worst_jac, e);
      EXPECT_LT(e, 1e-6) << "parameter " << p << " nx=" << m.nx();
    }
    // BPTT and forward sensitivities agree: Jᵀe = ½ ∇MSE · n_y (T − washout).
    VectorXd g = VectorXd::Zero(P);
    ev.Mse(m, c.u, c.y_target, c.washout, c.x0, c.xi0, &g);
    const VectorXd jte = J.transpose() * r;
    const VectorXd half_g = 0.5 * g * (ny * (cfg.T - cfg.washout));
    const double e = MaxRelErr(jte, half_g);
    worst_consistency = std::max(worst_consistency, e);
    EXPECT_LT(e, 1e-10) << "nx=" << m.nx();
  }
  const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  std::printf("[ fd ] Residual Jacobian: worst error %.2e; J^T e vs BPTT: worst %.2e (%.3f s)\n", worst_jac,
              worst_consistency, secs);
}

TEST(LstmSequenceEvaluator, WashoutNotShorterThanTheExperimentIsRejected) {
  const SeqCase c = MakeCase({3, 1, 1}, 10, 0, 61);
  LstmSequenceEvaluator ev;
  for (int washout : {10, 11}) {
    try {
      ev.Mse(c.model, c.u, c.y_target, washout, c.x0, c.xi0, nullptr);
      FAIL() << "Mse accepted washout " << washout;
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find("washout (" + std::to_string(washout) + ")"), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find("10 samples"), std::string::npos) << e.what();
    }
    double r[1];
    EXPECT_THROW(ev.Residuals(c.model, c.u, c.y_target, washout, c.x0, c.xi0, r, nullptr), std::invalid_argument);
  }
  // washout = T − 1 is the shortest valid window: one sample.
  const double mse = ev.Mse(c.model, c.u, c.y_target, 9, c.x0, c.xi0, nullptr);
  const MatrixXd y = c.model.Simulate(c.u, c.x0, c.xi0);
  EXPECT_NEAR(mse, (y.row(9) - c.y_target.row(9)).squaredNorm(), 1e-15);
}

// A negative washout is no window start either. As it is, Mse silently divides the sum over the T
// samples by n_y·(T − washout) > n_y·T, and Residuals fills only T·n_y of the (T − washout)·n_y rows
// its contract sizes. Both should refuse it like washout ≥ T.
TEST(LstmSequenceEvaluator, NegativeWashoutIsRejected) {
  const SeqCase c = MakeCase({3, 1, 1}, 10, 0, 61);
  LstmSequenceEvaluator ev;
  try {
    const double mse = ev.Mse(c.model, c.u, c.y_target, -2, c.x0, c.xi0, nullptr);
    ADD_FAILURE() << "Mse accepted washout -2 (returned " << mse << "; the full-window MSE is "
                  << ev.Mse(c.model, c.u, c.y_target, 0, c.x0, c.xi0, nullptr) << ")";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("washout"), std::string::npos) << e.what();
  }
  std::vector<double> r(12, std::nan(""));
  EXPECT_THROW(ev.Residuals(c.model, c.u, c.y_target, -2, c.x0, c.xi0, r.data(), nullptr), std::invalid_argument);
}

// ---- Parameters and Random ---------------------------------------------------------------------------

TEST(LstmParams, RoundTripAndLayout) {
  for (Shape s : {Shape{1, 1, 1}, Shape{3, 2, 2}, Shape{7, 1, 1}}) {
    const LstmModel m = RandomNet(s.nx, s.nu, s.ny, 71 + s.nx);
    const int nx = s.nx, nu = s.nu, ny = s.ny;
    // θ = [vec(W); vec(U); b; vec(C); b_y].
    EXPECT_EQ(m.offset_W(), 0);
    EXPECT_EQ(m.offset_U(), 4 * nx * nu);
    EXPECT_EQ(m.offset_b(), 4 * nx * nu + 4 * nx * nx);
    EXPECT_EQ(m.offset_C(), m.offset_b() + 4 * nx);
    EXPECT_EQ(m.offset_by(), m.offset_C() + ny * nx);
    EXPECT_EQ(m.num_params(), 4 * nx * (nu + nx + 1) + ny * nx + ny);
    const VectorXd theta = m.params();
    ASSERT_EQ(theta.size(), m.num_params());
    // Column-major vec of each block.
    EXPECT_EQ(theta[m.offset_W() + (nu - 1) * 4 * nx + 2], m.W(2, nu - 1));
    EXPECT_EQ(theta[m.offset_U() + (nx - 1) * 4 * nx + 4 * nx - 1], m.U(4 * nx - 1, nx - 1));
    EXPECT_EQ(theta[m.offset_b() + 4 * nx - 1], m.b[4 * nx - 1]);
    EXPECT_EQ(theta[m.offset_C() + (nx - 1) * ny + (ny - 1)], m.C(ny - 1, nx - 1));
    EXPECT_EQ(theta[m.offset_by() + ny - 1], m.b_y[ny - 1]);
    // SetParams(GetParams) is the identity, and GetParams(SetParams(θ')) = θ'.
    LstmModel m2(nx, nu, ny);
    m2.SetParams(theta.data());
    EXPECT_EQ(m2.W, m.W);
    EXPECT_EQ(m2.U, m.U);
    EXPECT_EQ(m2.b, m.b);
    EXPECT_EQ(m2.C, m.C);
    EXPECT_EQ(m2.b_y, m.b_y);
    std::vector<double> raw(m.num_params());
    m2.GetParams(raw.data());
    EXPECT_EQ(Eigen::Map<const VectorXd>(raw.data(), m.num_params()), theta);
    VectorXd theta2 = theta;
    theta2[m.offset_U() + 1] += 1.0;  // U(1, 0)
    m2.SetParams(theta2.data());
    EXPECT_EQ(m2.U(1, 0), m.U(1, 0) + 1.0);
    EXPECT_EQ(m2.params(), theta2);
  }
}

TEST(LstmRandom, IsDeterministicAndWithinScale) {
  const LstmModel a = LstmModel::Random(4, 2, 2, 1234), b = LstmModel::Random(4, 2, 2, 1234);
  EXPECT_EQ(a.params(), b.params());
  const LstmModel c = LstmModel::Random(4, 2, 2, 1235);
  EXPECT_GT((a.params() - c.params()).norm(), 0.1);
  EXPECT_TRUE(a.AllFinite());
  EXPECT_EQ(a.b_y, VectorXd::Zero(2));
  // Default scale 1/√n_x (= 0.5 here); explicit scale is honoured.
  EXPECT_LE(a.W.cwiseAbs().maxCoeff(), 0.5);
  EXPECT_LE(a.U.cwiseAbs().maxCoeff(), 0.5);
  EXPECT_LE(a.C.cwiseAbs().maxCoeff(), 0.5);
  const LstmModel s = LstmModel::Random(4, 2, 2, 1234, 0.05);
  EXPECT_LE(s.U.cwiseAbs().maxCoeff(), 0.05);
  EXPECT_GT(s.U.cwiseAbs().maxCoeff(), 0.02);  // uses the range, not a degenerate fill
}

// lstm.h documents Random as "weights and biases uniform in [−scale, scale], b_y = 0" (δISS
// training starts from a shrunk random network, TrainingProblem::InitialModel, so no forget-gate bias
// offset is wanted).
TEST(LstmRandom, FollowsDocumentedContract) {
  const LstmModel m = LstmModel::Random(5, 1, 1, 77, 0.3);
  EXPECT_EQ(m.b_y, VectorXd::Zero(1));
  EXPECT_LE(m.b.cwiseAbs().maxCoeff(), 0.3);
  EXPECT_LE(m.U.cwiseAbs().maxCoeff(), 0.3);
  EXPECT_GT(m.bg(kGateF).cwiseAbs().maxCoeff(), 0.0);
}

}  // namespace
}  // namespace issmpc
