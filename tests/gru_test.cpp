// Tests of the state-space GRU of gru.h (framework/src/model/gru.cpp, gru_sequence.cpp): one step
// against a reference written here gate by gate, the step Jacobians, the invariance of the unit box,
// the free-run output convention, the exact derivatives of the sequence evaluator (BPTT gradient,
// forward-sensitivity Jacobian) against central finite differences for every parameter, the "does not
// allocate" claims, and the authors' published GRU for the pH reactor (docs/models.md) replayed on the
// test split of Dataset_6000.mat. All seeds are fixed.
//
// Finite-difference tolerances: a central difference with step h has truncation error ~h²·|f'''|/6
// and rounding error ~ε·|f|/h (ε = 2.2e-16). With h = 1e-6 on unit-scale quantities (the step) that
// is ~1e-12 + ~2e-10, with h = 1e-5·max(1, |θ_p|) (the sequence, whose loss sums ~20 steps) ~1e-10 +
// ~2e-11·|L|; the 1e-6 relative tolerances leave a margin of more than 1000 over both, while a wrong
// term in a derivative shows as an error of order 1.
#include "issmpc/gru.h"
#include "issmpc/gru_sequence.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <stdexcept>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "issmpc/dataset.h"
#include "issmpc/rng.h"
#include "issmpc/trainer.h"
#include "support/malloc_counter.h"
#include "test_util.h"

namespace issmpc {
namespace {

using Eigen::MatrixXd;
using Eigen::VectorXd;

VectorXd RefSigmoid(const VectorXd& v) { return (1.0 + (-v.array()).exp()).inverse().matrix(); }
VectorXd RefTanh(const VectorXd& v) { return v.array().tanh().matrix(); }

// gru.h's equations as printed, one gate at a time (no stacked buffer, no fused loop).
VectorXd ReferenceStep(const GruModel& m, const VectorXd& x, const VectorXd& u) {
  const VectorXd z = RefSigmoid(m.Wg(kGruGateZ) * u + m.Ug(kGruGateZ) * x + m.bg(kGruGateZ));
  const VectorXd f = RefSigmoid(m.Wg(kGruGateF) * u + m.Ug(kGruGateF) * x + m.bg(kGruGateF));
  const VectorXd r = RefTanh(m.Wg(kGruGateR) * u + m.Ug(kGruGateR) * f.cwiseProduct(x) + m.bg(kGruGateR));
  return z.cwiseProduct(x) + (VectorXd::Ones(x.size()) - z).cwiseProduct(r);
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
GruModel RandomNet(int nx, int nu, int ny, std::uint64_t seed, double scale = -1.0) {
  GruModel m = GruModel::Random(nx, nu, ny, seed, scale);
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

TEST(GruStep, MatchesReferenceImplementation) {
  int cases = 0;
  for (int nx : {1, 3, 8, 128, 129}) {  // 129 > the 128-state stack buffer of Step: heap path
    for (int nu : {1, 2}) {
      for (std::uint64_t seed = 1; seed <= 3; ++seed) {
        for (double scale : {0.3, 1.5}) {
          const GruModel m = RandomNet(nx, nu, 1, 100 * seed + nx, scale);
          Rng rng(seed, nx * 10 + nu);
          for (int rep = 0; rep < 3; ++rep) {
            const VectorXd x = RandomVec(rng, nx, -1.5, 1.5), u = RandomVec(rng, nu, -1, 1);
            const VectorXd xr = ReferenceStep(m, x, u);
            VectorXd xn(nx);
            m.Step(x, u, xn);
            for (int j = 0; j < nx; ++j) ASSERT_NEAR(xn[j], xr[j], 1e-14 * (1 + std::abs(xr[j]))) << nx << " " << j;
            VectorXd xa = x;  // aliasing in/out: Step(x, u, x)
            m.Step(xa, u, xa);
            EXPECT_EQ(xa, xn);
            ++cases;
          }
        }
      }
    }
  }
  EXPECT_EQ(cases, 5 * 2 * 3 * 2 * 3);
}

TEST(GruStep, OutputIsAffineInX) {
  const GruModel m = RandomNet(3, 1, 2, 5);
  const VectorXd x = (VectorXd(3) << 0.2, -0.7, 0.4).finished();
  VectorXd y(2);
  m.Output(x, y);
  EXPECT_NEAR((y - (m.C * x + m.b_y)).norm(), 0.0, 1e-15);
}

TEST(GruStep, ConstructorRejectsEmptyDimensions) {
  EXPECT_THROW(GruModel(0, 1, 1), std::invalid_argument);  // API misuse, not user input
  EXPECT_THROW(GruModel(1, 0, 1), std::invalid_argument);
  try {
    GruModel m(3, 1, 0);
    FAIL() << "n_y = 0 accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("n_y = 0"), std::string::npos) << e.what();
  }
}

TEST(GruStep, WrongSizesAreRejectedNotRead) {
  const GruModel m = RandomNet(3, 2, 1, 6);
  VectorXd x(3), x_short(2), u(2), u_long(3), xn(3), y(1), y_long(2);
  x.setZero();
  x_short.setZero();
  u.setZero();
  u_long.setZero();
  MatrixXd dx(3, 3), du(3, 2), dx_bad(3, 2), du_bad(2, 2);
  EXPECT_THROW(m.Step(x_short, u, xn), std::invalid_argument);
  EXPECT_THROW(m.Step(x, u_long, xn), std::invalid_argument);
  EXPECT_THROW(m.Step(x, u, x_short), std::invalid_argument);
  EXPECT_THROW(m.StepJacobians(x, u, xn, dx_bad, du), std::invalid_argument);
  EXPECT_THROW(m.StepJacobians(x, u, xn, dx, du_bad), std::invalid_argument);
  EXPECT_THROW(m.Output(x_short, y), std::invalid_argument);
  EXPECT_THROW(m.Output(x, y_long), std::invalid_argument);
  EXPECT_THROW(m.Simulate(MatrixXd::Zero(4, 1), x), std::invalid_argument);
  EXPECT_THROW(m.Simulate(MatrixXd::Zero(4, 2), x_short), std::invalid_argument);
  try {
    m.Step(x, u_long, xn);
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("u has 3 entries, the model needs 2"), std::string::npos) << e.what();
  }
  // The weights are public members: a block of the wrong shape is refused, not read past its end.
  GruModel bad = m;
  bad.U.resize(6, 3);
  try {
    bad.Step(x, u, xn);
    ADD_FAILURE() << "a 6 x 3 U accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("GruModel::Step: the GRU's U is 6 x 3"), std::string::npos) << e.what();
  }
  EXPECT_THROW(bad.StepJacobians(x, u, xn, dx, du), std::invalid_argument);
  GruModel bad_c = m;
  bad_c.C.resize(1, 2);
  EXPECT_THROW(bad_c.Output(x, y), std::invalid_argument);
  GruSequenceEvaluator ev;
  EXPECT_THROW(ev.Mse(bad, MatrixXd::Zero(4, 2), MatrixXd::Zero(4, 1), 0, x, nullptr), std::invalid_argument);
}

// Central differences of Step in every component of x and u (tolerance: see the file's head).
double CheckStepJacobians(const GruModel& m, const VectorXd& x, const VectorXd& u) {
  const int nx = m.nx(), nu = m.nu();
  VectorXd xn(nx), xs(nx);
  MatrixXd d_x(nx, nx), d_u(nx, nu);
  m.StepJacobians(x, u, xn, d_x, d_u);
  m.Step(x, u, xs);
  EXPECT_NEAR((xn - xs).cwiseAbs().maxCoeff(), 0.0, 1e-15);
  double worst = 0;
  const double h = 1e-6;
  // Column c of ∂x⁺/∂x (in_x) or ∂x⁺/∂u against the central difference in that component.
  auto check = [&](bool in_x, int c) {
    VectorXd xp = x, xm = x, up = u, um = u, fp(nx), fm(nx);
    (in_x ? xp : up)[c] += h;
    (in_x ? xm : um)[c] -= h;
    m.Step(xp, up, fp);
    m.Step(xm, um, fm);
    const VectorXd fd = (fp - fm) / (2 * h);
    const VectorXd analytic = in_x ? d_x.col(c) : d_u.col(c);
    const double e = MaxRelErr(analytic, fd);
    worst = std::max(worst, e);
    EXPECT_LT(e, 1e-6) << (in_x ? "dx+/dx" : "dx+/du") << ", column " << c << ", nx=" << nx;
    EXPECT_LT((analytic - fd).cwiseAbs().maxCoeff(), 1e-8) << (in_x ? "dx+/dx" : "dx+/du") << ", column " << c;
  };
  for (int c = 0; c < nx; ++c) check(true, c);
  for (int c = 0; c < nu; ++c) check(false, c);
  // Aliased state: StepJacobians(x, u, x, …) gives the same.
  VectorXd xa = x;
  MatrixXd d_x2(nx, nx), d_u2(nx, nu);
  m.StepJacobians(xa, u, xa, d_x2, d_u2);
  EXPECT_EQ(xa, xn);
  EXPECT_EQ(d_x2, d_x);
  EXPECT_EQ(d_u2, d_u);
  return worst;
}

TEST(GruStepJacobians, MatchCentralFiniteDifferences) {
  double worst = 0;
  for (int nx : {1, 3, 8, 20}) {
    for (int nu : {1, 2}) {
      for (std::uint64_t seed = 1; seed <= 3; ++seed) {
        const GruModel m = RandomNet(nx, nu, 1, 200 + seed * 7 + nx, 1.2);
        Rng rng(seed, 300 + nx);
        worst = std::max(worst, CheckStepJacobians(m, RandomVec(rng, nx, -1, 1), RandomVec(rng, nu, -1, 1)));
      }
    }
  }
  // The heap path beyond 128 states, once.
  const GruModel big = RandomNet(130, 1, 1, 9, 0.2);
  Rng rng(9, 1);
  worst = std::max(worst, CheckStepJacobians(big, RandomVec(rng, 130, -1, 1), RandomVec(rng, 1, -1, 1)));
  std::printf("[ fd ] StepJacobians: worst relative error %.2e\n", worst);
}

// ---- The invariant set -------------------------------------------------------------------------------

// x⁺ = z ∘ x + (1 − z) ∘ r with z ∈ (0, 1), |r| < 1: from ‖x‖∞ ≤ 1, ‖x⁺‖∞ < 1 for any u (gru.h). In
// floating point the margin is (1 − z)(1 − |r|), which rounds away once a gate saturates (σ(a) = 1 for
// a ≳ 37, tanh(a) = 1 for a ≳ 19): so the strict bound is checked on networks whose pre-activations
// stay within ±8 (margin ≥ σ(−8)(1 − tanh 8) ≈ 8e-11, far above rounding), and ‖x⁺‖∞ ≤ 1 on
// saturating ones (a convex combination of numbers in [−1, 1] rounds into [−1, 1]).
TEST(GruInvariantSet, UnitBoxIsInvariant) {
  int checked = 0;
  for (int nx : {1, 3, 8}) {
    for (int nu : {1, 2}) {
      for (std::uint64_t seed = 1; seed <= 4; ++seed) {
        const double u_max = 5.0;
        GruModel m = RandomNet(nx, nu, 1, 400 + seed * 11 + nx, 2.0);
        // Scale so that every pre-activation is at most 8 in magnitude for ‖x‖∞ ≤ 1, ‖u‖∞ ≤ u_max.
        const double bound =
            (m.W.cwiseAbs().rowwise().sum() * u_max + m.U.cwiseAbs().rowwise().sum() + m.b.cwiseAbs()).maxCoeff();
        GruModel tame = m;
        tame.W *= 8.0 / bound;
        tame.U *= 8.0 / bound;
        tame.b *= 8.0 / bound;
        GruModel wild = m;  // saturating gates
        wild.W *= 50.0;
        wild.U *= 50.0;
        wild.b *= 50.0;
        Rng rng(seed, 500 + nx);
        for (int rep = 0; rep < 200; ++rep) {
          VectorXd x = RandomVec(rng, nx, -1, 1);
          if (rep % 2 == 0) x = x.array().sign().matrix();  // vertices of the box
          if (rep % 5 == 0) x[0] = 1.0;
          const VectorXd u = RandomVec(rng, nu, -u_max, u_max);
          VectorXd xn(nx);
          tame.Step(x, u, xn);
          ASSERT_LT(xn.cwiseAbs().maxCoeff(), 1.0) << "nx=" << nx << " rep=" << rep;
          wild.Step(x, 40.0 * u, xn);
          ASSERT_LE(xn.cwiseAbs().maxCoeff(), 1.0) << "nx=" << nx << " rep=" << rep;
          ++checked;
        }
      }
    }
  }
  EXPECT_EQ(checked, 3 * 2 * 4 * 200);
}

// ---- Simulate ----------------------------------------------------------------------------------------

TEST(GruSimulate, OutputIsReadFromXBeforeTheInputIsApplied) {
  const int nx = 3, nu = 2, ny = 2, T = 12;
  const GruModel m = RandomNet(nx, nu, ny, 9, 1.0);
  Rng rng(9, 1);
  const MatrixXd u = RandomMat(rng, T, nu, -1, 1);
  const VectorXd x0 = RandomVec(rng, nx, -1, 1);
  const MatrixXd y = m.Simulate(u, x0);
  ASSERT_EQ(y.rows(), T);
  ASSERT_EQ(y.cols(), ny);
  // The whole run against Step and the reference step; y(0) = C x0 + b_y (no feedthrough of u(0)).
  VectorXd x = x0, x_ref = x0, yk(ny);
  for (int k = 0; k < T; ++k) {
    m.Output(x, yk);
    EXPECT_EQ(y.row(k), yk.transpose()) << "k=" << k;
    EXPECT_NEAR((y.row(k).transpose() - (m.C * x_ref + m.b_y)).norm(), 0.0, 1e-13) << "k=" << k;
    const VectorXd uk = u.row(k).transpose();
    m.Step(x, uk, x);
    x_ref = ReferenceStep(m, x_ref, uk);
  }
  // u(T−1) is never seen by the outputs; u(k) first shows in y(k+1).
  MatrixXd u2 = u;
  u2.row(T - 1).setConstant(0.77);
  EXPECT_EQ(m.Simulate(u2, x0), y);
  u2 = u;
  u2(4, 0) += 0.5;
  const MatrixXd y2 = m.Simulate(u2, x0);
  EXPECT_EQ(y2.topRows(5), y.topRows(5));
  EXPECT_GT((y2.row(5) - y.row(5)).norm(), 1e-6);
}

// ---- Parameters and Random ---------------------------------------------------------------------------

TEST(GruParams, RoundTripAndLayout) {
  for (Shape s : {Shape{1, 1, 1}, Shape{3, 2, 2}, Shape{8, 1, 1}}) {
    const GruModel m = RandomNet(s.nx, s.nu, s.ny, 71 + s.nx);
    const int nx = s.nx, nu = s.nu, ny = s.ny;
    // θ = [vec(W); vec(U); b; vec(C); b_y], gates stacked [z; f; r].
    EXPECT_EQ(m.offset_W(), 0);
    EXPECT_EQ(m.offset_U(), 3 * nx * nu);
    EXPECT_EQ(m.offset_b(), 3 * nx * nu + 3 * nx * nx);
    EXPECT_EQ(m.offset_C(), m.offset_b() + 3 * nx);
    EXPECT_EQ(m.offset_by(), m.offset_C() + ny * nx);
    EXPECT_EQ(m.num_params(), 3 * nx * (nu + nx + 1) + ny * nx + ny);
    const VectorXd theta = m.params();
    ASSERT_EQ(theta.size(), m.num_params());
    EXPECT_EQ(theta[m.offset_W() + (nu - 1) * 3 * nx + 2], m.W(2, nu - 1));
    EXPECT_EQ(theta[m.offset_U() + (nx - 1) * 3 * nx + 3 * nx - 1], m.U(3 * nx - 1, nx - 1));
    EXPECT_EQ(theta[m.offset_b() + 3 * nx - 1], m.b[3 * nx - 1]);
    EXPECT_EQ(theta[m.offset_C() + (nx - 1) * ny + (ny - 1)], m.C(ny - 1, nx - 1));
    EXPECT_EQ(theta[m.offset_by() + ny - 1], m.b_y[ny - 1]);
    EXPECT_EQ(m.Ug(kGruGateR)(0, 0), m.U(2 * nx, 0));  // gate blocks are row blocks
    GruModel m2(nx, nu, ny);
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

TEST(GruRandom, IsDeterministicAndWithinScale) {
  const GruModel a = GruModel::Random(4, 2, 2, 1234), b = GruModel::Random(4, 2, 2, 1234);
  EXPECT_EQ(a.params(), b.params());
  EXPECT_GT((a.params() - GruModel::Random(4, 2, 2, 1235).params()).norm(), 0.1);
  EXPECT_TRUE(a.AllFinite());
  EXPECT_EQ(a.b_y, VectorXd::Zero(2));
  EXPECT_LE(a.U.cwiseAbs().maxCoeff(), 0.5);  // default scale 1/√n_x
  EXPECT_LE(a.W.cwiseAbs().maxCoeff(), 0.5);
  const GruModel s = GruModel::Random(4, 2, 2, 1234, 0.05);
  EXPECT_LE(s.U.cwiseAbs().maxCoeff(), 0.05);
  EXPECT_GT(s.U.cwiseAbs().maxCoeff(), 0.02);
  GruModel n = s;
  n.U(1, 1) = std::nan("");
  EXPECT_FALSE(n.AllFinite());
}

// ---- Sequence evaluator ------------------------------------------------------------------------------

struct SeqCase {
  GruModel model;
  MatrixXd u, y_target;
  VectorXd x0;
  int washout;
};

SeqCase MakeCase(Shape s, int T, int washout, std::uint64_t seed, double scale = 1.0) {
  SeqCase c;
  c.model = RandomNet(s.nx, s.nu, s.ny, seed, scale);
  Rng rng(seed, 4242);
  c.u = RandomMat(rng, T, s.nu, -1, 1);
  c.y_target = RandomMat(rng, T, s.ny, -1, 1);
  c.x0 = RandomVec(rng, s.nx, -1, 1);  // nonzero initial state
  c.washout = washout;
  return c;
}

double DirectMse(const SeqCase& c, const GruModel& m) {
  const MatrixXd y = m.Simulate(c.u, c.x0);
  const int T = static_cast<int>(c.u.rows());
  return (y - c.y_target).bottomRows(T - c.washout).squaredNorm() / (m.ny() * (T - c.washout));
}

TEST(GruSequenceEvaluator, MseValueMatchesDirectComputation) {
  for (Shape s : {Shape{1, 1, 1}, Shape{3, 2, 2}, Shape{8, 1, 2}}) {
    for (int washout : {0, 4}) {
      const SeqCase c = MakeCase(s, 30, washout, 11 + s.nx);
      GruSequenceEvaluator ev;
      const double mse = ev.Mse(c.model, c.u, c.y_target, c.washout, c.x0, nullptr);
      EXPECT_NEAR(mse, DirectMse(c, c.model), 1e-14 * (1 + mse)) << "nx=" << s.nx << " washout=" << washout;
    }
  }
}

// ∂MSE/∂θ by BPTT against central differences of the value, for every parameter.
double CheckMseGradientAllParams(const SeqCase& c, double tol) {
  GruSequenceEvaluator ev;
  const int P = c.model.num_params();
  VectorXd g = VectorXd::Zero(P);
  ev.Mse(c.model, c.u, c.y_target, c.washout, c.x0, &g);
  const VectorXd theta = c.model.params();
  VectorXd fd(P);
  GruModel mp = c.model;
  for (int p = 0; p < P; ++p) {
    const double h = 1e-5 * std::max(1.0, std::abs(theta[p]));
    VectorXd t = theta;
    t[p] = theta[p] + h;
    mp.SetParams(t.data());
    const double lp = ev.Mse(mp, c.u, c.y_target, c.washout, c.x0, nullptr);
    t[p] = theta[p] - h;
    mp.SetParams(t.data());
    const double lm = ev.Mse(mp, c.u, c.y_target, c.washout, c.x0, nullptr);
    fd[p] = (lp - lm) / (2 * h);
  }
  const double e = MaxRelErr(g, fd);
  EXPECT_LT(e, tol) << "nx=" << c.model.nx() << " nu=" << c.model.nu() << " ny=" << c.model.ny();
  // Every block of θ (each gate of W, U, b; C; b_y) gets a nonzero gradient.
  const int n = c.model.nx();
  for (int off : {c.model.offset_W(), c.model.offset_W() + n, c.model.offset_W() + 2 * n, c.model.offset_U(),
                  c.model.offset_U() + n, c.model.offset_U() + 2 * n, c.model.offset_b(), c.model.offset_b() + n,
                  c.model.offset_b() + 2 * n, c.model.offset_C(), c.model.offset_by()})
    EXPECT_GT(std::abs(g[off]), 0.0) << "offset " << off;
  return e;
}

TEST(GruSequenceEvaluator, MseGradientMatchesFiniteDifferencesForEveryParameter) {
  double worst = 0;
  int params_checked = 0;
  struct Cfg {
    Shape s;
    int T, washout;
    std::uint64_t seed;
  };
  for (const Cfg& cfg : {Cfg{{1, 1, 1}, 15, 0, 21}, Cfg{{3, 1, 1}, 25, 5, 22}, Cfg{{3, 2, 2}, 25, 3, 23},
                         Cfg{{8, 1, 2}, 20, 4, 24}, Cfg{{8, 2, 1}, 20, 0, 25}}) {
    const SeqCase c = MakeCase(cfg.s, cfg.T, cfg.washout, cfg.seed, 1.2);
    worst = std::max(worst, CheckMseGradientAllParams(c, 1e-6));
    params_checked += c.model.num_params();
  }
  std::printf("[ fd ] Mse gradient: %d parameters, worst relative error %.2e\n", params_checked, worst);
}

TEST(GruSequenceEvaluator, MseGradientIsAddedToTheGivenVector) {
  const SeqCase c = MakeCase({3, 2, 2}, 20, 2, 31);
  const int P = c.model.num_params();
  GruSequenceEvaluator ev;
  VectorXd g0 = VectorXd::Zero(P);
  const double l0 = ev.Mse(c.model, c.u, c.y_target, c.washout, c.x0, &g0);
  Rng rng(31, 5);
  const VectorXd base = RandomVec(rng, P, -3, 3);
  VectorXd g = base;
  EXPECT_EQ(ev.Mse(c.model, c.u, c.y_target, c.washout, c.x0, &g), l0);
  EXPECT_NEAR((g - (base + g0)).cwiseAbs().maxCoeff(), 0.0, 1e-14);
  ev.Mse(c.model, c.u, c.y_target, c.washout, c.x0, &g);
  EXPECT_NEAR((g - (base + 2 * g0)).cwiseAbs().maxCoeff(), 0.0, 1e-14);
}

void ResidualsOf(GruSequenceEvaluator& ev, const SeqCase& c, VectorXd* r, MatrixXd* J_row_major) {
  const int rows = (static_cast<int>(c.u.rows()) - c.washout) * c.model.ny();
  r->resize(rows);
  J_row_major->resize(c.model.num_params(), rows);  // column-major P × rows = row-major rows × P
  ev.Residuals(c.model, c.u, c.y_target, c.washout, c.x0, r->data(), J_row_major->data());
}

TEST(GruSequenceEvaluator, ReusedStorageGivesTheSameResultsAsAFreshEvaluator) {
  const SeqCase long_case = MakeCase({3, 2, 2}, 80, 5, 41);
  const SeqCase short_case = MakeCase({3, 2, 2}, 12, 2, 42);
  const SeqCase other_dims = MakeCase({8, 1, 1}, 9, 1, 43);
  GruSequenceEvaluator reused;
  VectorXd g, r;
  MatrixXd J;
  g.setZero(long_case.model.num_params());
  reused.Mse(long_case.model, long_case.u, long_case.y_target, long_case.washout, long_case.x0, &g);
  ResidualsOf(reused, long_case, &r, &J);
  for (const SeqCase* c : {&short_case, &other_dims, &short_case, &long_case}) {
    VectorXd g_reused = VectorXd::Zero(c->model.num_params()), g_fresh = g_reused, r_reused, r_fresh;
    MatrixXd J_reused, J_fresh;
    GruSequenceEvaluator fresh, fresh2;
    EXPECT_EQ(reused.Mse(c->model, c->u, c->y_target, c->washout, c->x0, &g_reused),
              fresh.Mse(c->model, c->u, c->y_target, c->washout, c->x0, &g_fresh));
    EXPECT_EQ(g_reused, g_fresh);
    ResidualsOf(reused, *c, &r_reused, &J_reused);
    ResidualsOf(fresh2, *c, &r_fresh, &J_fresh);
    EXPECT_EQ(r_reused, r_fresh);
    EXPECT_EQ(J_reused, J_fresh);
  }
}

// Every column of the forward-sensitivity Jacobian against central differences of the residuals;
// returns the worst error relative to the column's scale.
double CheckJacobianColumns(const SeqCase& c, const MatrixXd& J) {
  const GruModel& m = c.model;
  const int rows = static_cast<int>(J.rows());
  GruSequenceEvaluator ev;
  const VectorXd theta = m.params();
  GruModel mp = m;
  VectorXd rp(rows), rm(rows);
  double worst = 0;
  for (int p = 0; p < m.num_params(); ++p) {
    const double h = 1e-5 * std::max(1.0, std::abs(theta[p]));
    VectorXd t = theta;
    t[p] = theta[p] + h;
    mp.SetParams(t.data());
    ev.Residuals(mp, c.u, c.y_target, c.washout, c.x0, rp.data(), nullptr);
    t[p] = theta[p] - h;
    mp.SetParams(t.data());
    ev.Residuals(mp, c.u, c.y_target, c.washout, c.x0, rm.data(), nullptr);
    const VectorXd fd = (rp - rm) / (2 * h);
    const double e = (J.col(p) - fd).cwiseAbs().maxCoeff() / std::max(1.0, J.col(p).cwiseAbs().maxCoeff());
    worst = std::max(worst, e);
    EXPECT_LT(e, 1e-6) << "parameter " << p << " nx=" << m.nx();
  }
  return worst;
}

TEST(GruSequenceEvaluator, ResidualsAndJacobianMatchSimulationAndFiniteDifferences) {
  double worst_jac = 0, worst_consistency = 0;
  struct Cfg {
    Shape s;
    int T, washout;
    std::uint64_t seed;
  };
  for (const Cfg& cfg : {Cfg{{1, 1, 1}, 12, 0, 51}, Cfg{{3, 2, 2}, 20, 4, 52}, Cfg{{8, 1, 2}, 16, 3, 53}}) {
    const SeqCase c = MakeCase(cfg.s, cfg.T, cfg.washout, cfg.seed, 1.2);
    const GruModel& m = c.model;
    const int P = m.num_params(), ny = m.ny();
    GruSequenceEvaluator ev;
    VectorXd r;
    MatrixXd Jt;
    ResidualsOf(ev, c, &r, &Jt);
    const MatrixXd J = Jt.transpose();
    const MatrixXd y = m.Simulate(c.u, c.x0);  // e(k) = y(k) − y_target(k) for k ≥ washout
    for (int k = cfg.washout; k < cfg.T; ++k)
      for (int o = 0; o < ny; ++o)
        EXPECT_NEAR(r[(k - cfg.washout) * ny + o], y(k, o) - c.y_target(k, o), 1e-14) << "k=" << k << " o=" << o;
    VectorXd r_only(r.size());
    ev.Residuals(m, c.u, c.y_target, c.washout, c.x0, r_only.data(), nullptr);
    EXPECT_EQ(r_only, r);
    worst_jac = std::max(worst_jac, CheckJacobianColumns(c, J));
    // BPTT and forward sensitivities agree: Jᵀe = ½ ∇MSE · n_y (T − washout).
    VectorXd g = VectorXd::Zero(P);
    ev.Mse(m, c.u, c.y_target, c.washout, c.x0, &g);
    const double e = MaxRelErr(J.transpose() * r, 0.5 * g * (ny * (cfg.T - cfg.washout)));
    worst_consistency = std::max(worst_consistency, e);
    EXPECT_LT(e, 1e-10) << "nx=" << m.nx();
  }
  std::printf("[ fd ] Residual Jacobian: worst error %.2e; J^T e vs BPTT: worst %.2e\n", worst_jac, worst_consistency);
}

TEST(GruSequenceEvaluator, MisuseIsRejected) {
  const SeqCase c = MakeCase({3, 1, 1}, 10, 0, 61);
  GruSequenceEvaluator ev;
  double r[16];
  for (int washout : {-2, 10, 11}) {
    try {
      ev.Mse(c.model, c.u, c.y_target, washout, c.x0, nullptr);
      ADD_FAILURE() << "Mse accepted washout " << washout;
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find("washout (" + std::to_string(washout) + ")"), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find("10 samples"), std::string::npos) << e.what();
    }
    EXPECT_THROW(ev.Residuals(c.model, c.u, c.y_target, washout, c.x0, r, nullptr), std::invalid_argument);
  }
  VectorXd short_gradient = VectorXd::Zero(3);
  EXPECT_THROW(ev.Mse(c.model, c.u, c.y_target, 0, c.x0, &short_gradient), std::invalid_argument);
  EXPECT_THROW(ev.Mse(c.model, c.u, c.y_target.topRows(9), 0, c.x0, nullptr), std::invalid_argument);
  EXPECT_THROW(ev.Mse(c.model, MatrixXd::Zero(10, 2), c.y_target, 0, c.x0, nullptr), std::invalid_argument);
  EXPECT_THROW(ev.Residuals(c.model, c.u, c.y_target, 0, VectorXd::Zero(2), r, nullptr), std::invalid_argument);
  EXPECT_THROW(ev.Mse(GruModel(), c.u, c.y_target, 0, c.x0, nullptr), std::invalid_argument);
  // washout = T − 1 is the shortest valid window: one sample.
  const MatrixXd y = c.model.Simulate(c.u, c.x0);
  EXPECT_NEAR(ev.Mse(c.model, c.u, c.y_target, 9, c.x0, nullptr), (y.row(9) - c.y_target.row(9)).squaredNorm(), 1e-15);
}

// ---- allocation ----------------------------------------------------------------------------------

TEST(GruAllocation, StepJacobiansAndRepeatedEvaluationsDoNotAllocate) {
#ifndef ISSMPC_MALLOC_COUNTER
  GTEST_SKIP() << "malloc counting is off under sanitizers";
#else
  for (int nx : {8, 128}) {  // up to 128 states the step's work vectors live on the stack
    const GruModel m = RandomNet(nx, 1, 1, 3, 0.5);
    VectorXd x = VectorXd::Constant(nx, 0.1), xn(nx), u = VectorXd::Constant(1, 0.2);
    MatrixXd d_x(nx, nx), d_u(nx, 1);
    EXPECT_EQ(test::CountAllocations([&] { m.Step(x, u, xn); }), 0) << nx;
    EXPECT_EQ(test::CountAllocations([&] { m.Step(x, u, x); }), 0) << nx;
    EXPECT_EQ(test::CountAllocations([&] { m.StepJacobians(x, u, xn, d_x, d_u); }), 0) << nx;
  }
  const SeqCase c = MakeCase({8, 1, 1}, 60, 5, 71);
  GruSequenceEvaluator ev;
  VectorXd g = VectorXd::Zero(c.model.num_params()), r;
  MatrixXd J;
  ev.Mse(c.model, c.u, c.y_target, c.washout, c.x0, &g);
  ResidualsOf(ev, c, &r, &J);
  EXPECT_EQ(test::CountAllocations([&] { ev.Mse(c.model, c.u, c.y_target, c.washout, c.x0, &g); }), 0);
  EXPECT_EQ(
      test::CountAllocations([&] { ev.Residuals(c.model, c.u, c.y_target, c.washout, c.x0, r.data(), J.data()); }), 0);
#endif
}

// ---- The authors' published GRU (docs/models.md) ------------------------------------------------------

MatrixXd JsonMatrix(const nlohmann::json& rows) {
  MatrixXd m(rows.size(), rows.at(0).size());
  for (Eigen::Index i = 0; i < m.rows(); ++i)
    for (Eigen::Index j = 0; j < m.cols(); ++j) m(i, j) = rows.at(i).at(j).get<double>();
  return m;
}
VectorXd JsonVector(const nlohmann::json& v) {
  VectorXd x(v.size());
  for (Eigen::Index i = 0; i < x.size(); ++i) x[i] = v.at(i).get<double>();
  return x;
}

// The file writes x⁺ = (1 − z) ∘ x + z ∘ r; gru.h's update gate is its 1 − z = σ(−a_z): negate W_z, U_z, b_z.
GruModel AuthorsGru(const nlohmann::json& j) {
  const MatrixXd Uz = JsonMatrix(j.at("Uz"));
  const int nx = static_cast<int>(Uz.rows());
  GruModel m(nx, static_cast<int>(JsonMatrix(j.at("Wz")).cols()), static_cast<int>(JsonMatrix(j.at("C")).rows()));
  m.Wg(kGruGateZ) = -JsonMatrix(j.at("Wz"));
  m.Ug(kGruGateZ) = -Uz;
  m.bg(kGruGateZ) = -JsonVector(j.at("bz"));
  m.Wg(kGruGateF) = JsonMatrix(j.at("Wf"));
  m.Ug(kGruGateF) = JsonMatrix(j.at("Uf"));
  m.bg(kGruGateF) = JsonVector(j.at("bf"));
  m.Wg(kGruGateR) = JsonMatrix(j.at("Wr"));
  m.Ug(kGruGateR) = JsonMatrix(j.at("Ur"));
  m.bg(kGruGateR) = JsonVector(j.at("br"));
  m.C = JsonMatrix(j.at("C"));
  m.b_y = JsonVector(j.at("c"));
  return m;
}

// Golden numbers: the authors' published GRU (docs/models.md), an 8-state GRU trained on
// Dataset_6000.mat, with its own scalers u_n = (q3 − u_bias)/u_scale, pH = y_n·y_scale + y_bias, and
// the first predicted pH values and test FITs (this project's 2-norm FIT) of its free run from x = 0.
TEST(GruAuthorsModel, ReplaysTheTestSplitFromZero) {
  ISSMPC_REQUIRE_SHARED_DATA(model_path, "gru_ph10s_authors.json");
  ISSMPC_REQUIRE_SHARED_DATA(data_path, "Dataset_6000.mat");
  std::ifstream in(model_path);
  const nlohmann::json file = nlohmann::json::parse(in);
  ASSERT_EQ(file.size(), 1u);
  const nlohmann::json& j = file.begin().value();
  const GruModel m = AuthorsGru(j);
  ASSERT_EQ(m.nx(), 8);
  const Dataset d = LoadDataset(data_path);
  ASSERT_EQ(d.test.size(), 1u);
  const Experiment& test = d.test[0];
  ASSERT_EQ(test.num_samples(), 2500);
  const MatrixXd u_n = (test.u.array() - j.at("u_bias").get<double>()) / j.at("u_scale").get<double>();
  const MatrixXd y_ph =
      m.Simulate(u_n, VectorXd::Zero(m.nx())).array() * j.at("y_scale").get<double>() + j.at("y_bias").get<double>();
  const nlohmann::json& derived = j.at("derived");
  const VectorXd first5 = JsonVector(derived.at("test_y_first5"));
  for (int k = 0; k < 5; ++k) EXPECT_NEAR(y_ph(k, 0), first5[k], 1e-9) << "k=" << k;
  const double fit_all = FitPercent(test.y, y_ph);
  const double fit_after150 = FitPercent(test.y.bottomRows(2350), y_ph.bottomRows(2350));
  EXPECT_NEAR(fit_all, 96.83137527092323, 1e-6);
  EXPECT_NEAR(fit_after150, 97.08595549369616, 1e-6);
  EXPECT_NEAR(fit_all, derived.at("test_FIT2_x0zero_all").get<double>(), 1e-6);
  EXPECT_NEAR(fit_after150, derived.at("test_FIT2_x0zero_after150").get<double>(), 1e-6);
  std::printf("[ gru ] authors' GRU from x = 0: test FIT %.10f %% (all), %.10f %% (k >= 150)\n", fit_all, fit_after150);
  // The free run stays in the unit box (gru.h's invariant set) all the way.
  VectorXd x = VectorXd::Zero(m.nx()), uk(1);
  for (int k = 0; k < test.num_samples(); ++k) {
    uk[0] = u_n(k, 0);
    m.Step(x, uk, x);
    ASSERT_LT(x.cwiseAbs().maxCoeff(), 1.0) << "k=" << k;
  }
}

}  // namespace
}  // namespace issmpc
