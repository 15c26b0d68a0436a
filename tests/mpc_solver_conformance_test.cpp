// The mpc_solver conformance suite (after Drake's optimization_examples): every
// mpc_solver plugin of the build (and for ipopt each `hessian` option) solves the same test problems
// with KNOWN optima, derived by hand below, through the seam MpcSolver::Solve; then the paper's MPC
// (MpcProblem on the certified fixture LSTM) against a KKT-checked tight reference, and in closed
// loop with MpcController's warm starts. Also here: the seam's own contract (validation,
// projection, counting, final-point checks, no allocation) with a scripted fake solver, and two
// measurements (DISABLED_: run with --gtest_also_run_disabled_tests): Ipopt's warm-start tuning
// and per-plugin iterations and solve times.
#include <gtest/gtest.h>

#include <Eigen/Core>
#include <Eigen/QR>
#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <functional>
#include <limits>
#include <map>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

#include "issmpc/certificate.h"
#include "issmpc/error.h"
#include "issmpc/lstm.h"
#include "issmpc/lstm_io.h"
#include "issmpc/mpc.h"
#include "issmpc/options.h"
#include "issmpc/plugin.h"
#include "support/malloc_counter.h"
#include "support/ph_lstm_fixture.h"
#include "test_util.h"

namespace issmpc {
namespace {

using test::CountAllocations;

using RowMajor = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

// ---- test problems --------------------------------------------------------------------------------

/// An NLP that counts the Cost/Residuals calls made on it, so the seam's count can be checked.
class CountedNlp : public MpcNlp {
 public:
  int calls = 0;  ///< Cost + Residuals calls
};

/// f(z) = ‖r(z)‖² + constant_cost() with ∇f = 2 Jᵀ r, from a subclass's Eval(z, r, J).
class SumOfSquaresNlp : public CountedNlp {
 public:
  SumOfSquaresNlp(int n, int m, Eigen::VectorXd lower, Eigen::VectorXd upper)
      : n_(n), m_(m), lower_(std::move(lower)), upper_(std::move(upper)), r_(m), J_(m, n) {}
  int num_variables() const override { return n_; }
  int num_residuals() const override { return m_; }
  const Eigen::VectorXd& lower() const override { return lower_; }
  const Eigen::VectorXd& upper() const override { return upper_; }
  double Cost(const double* z, double* gradient) override {
    ++calls;
    Eval(z, r_.data(), gradient != nullptr ? J_.data() : nullptr);
    if (gradient != nullptr) Eigen::Map<Eigen::VectorXd>(gradient, n_) = 2.0 * J_.transpose() * r_;
    return r_.squaredNorm() + constant_cost();
  }
  void Residuals(const double* z, double* residuals, double* jacobian_row_major) override {
    ++calls;
    Eval(z, residuals, jacobian_row_major);
  }
  void set_bounds(Eigen::VectorXd lower, Eigen::VectorXd upper) {
    lower_ = std::move(lower);
    upper_ = std::move(upper);
  }

 protected:
  /// r(z) and, if J is not null, ∂r/∂z row-major.
  virtual void Eval(const double* z, double* r, double* J) const = 0;

 private:
  int n_, m_;
  Eigen::VectorXd lower_, upper_;
  Eigen::VectorXd r_;
  RowMajor J_;
};

Eigen::VectorXd Vec(std::initializer_list<double> v) {
  Eigen::VectorXd out(static_cast<Eigen::Index>(v.size()));
  std::copy(v.begin(), v.end(), out.data());
  return out;
}

/// Linear least squares r(z) = M (z − z_u) + e with Mᵀe = 0 and M of full column rank. Then
///   f(z) = (z − z_u)ᵀ MᵀM (z − z_u) + 2 eᵀM (z − z_u) + ‖e‖² = (z − z_u)ᵀ MᵀM (z − z_u) + ‖e‖²,
/// a strictly convex quadratic whose unconstrained minimiser is z_u with f = ‖e‖², and whose
/// bound-constrained minimiser is the unique KKT point (derived per case below). ∇²f = 2 MᵀM.
class LinearLsq final : public SumOfSquaresNlp {
 public:
  LinearLsq(RowMajor M, Eigen::VectorXd z_u, Eigen::VectorXd e, Eigen::VectorXd lower, Eigen::VectorXd upper)
      : SumOfSquaresNlp(static_cast<int>(M.cols()), static_cast<int>(M.rows()), std::move(lower), std::move(upper)),
        M_(std::move(M)),
        z_u_(std::move(z_u)),
        e_(std::move(e)) {}
  void Hessian(const double*, double* H) override {
    Eigen::Map<RowMajor>(H, M_.cols(), M_.cols()) = 2.0 * M_.transpose() * M_;
  }

 private:
  void Eval(const double* z, double* r, double* J) const override {
    Eigen::Map<Eigen::VectorXd>(r, M_.rows()) = M_ * (Eigen::Map<const Eigen::VectorXd>(z, M_.cols()) - z_u_) + e_;
    if (J != nullptr) Eigen::Map<RowMajor>(J, M_.rows(), M_.cols()) = M_;
  }
  RowMajor M_;
  Eigen::VectorXd z_u_, e_;
};

/// M (5×3) with rows e₁, e₂, e₃, e₁+e₂, e₂+e₃:  MᵀM = [2 1 0; 1 3 1; 0 1 2] (positive definite).
/// e = 0.1·(−1, −2, −1, 1, 1): Mᵀe = 0.1·(−1+1, −2+1+1, −1+1) = 0, ‖e‖² = 0.08.
RowMajor CoupledM() {
  RowMajor M(5, 3);
  M << 1, 0, 0, 0, 1, 0, 0, 0, 1, 1, 1, 0, 0, 1, 1;
  return M;
}
Eigen::VectorXd CoupledE() { return 0.1 * Vec({-1, -2, -1, 1, 1}); }

/// (a) interior optimum. z_u = (0.3, −0.2, 0.5) lies inside [−1, 1]³, so z* = z_u, f* = ‖e‖² = 0.08.
std::unique_ptr<LinearLsq> ConvexInterior() {
  return std::make_unique<LinearLsq>(CoupledM(), Vec({0.3, -0.2, 0.5}), CoupledE(), Eigen::VectorXd::Constant(3, -1),
                                     Eigen::VectorXd::Constant(3, 1));
}

/// (b1) active bounds, separable. M (4×3) with orthogonal columns (1,1,0,0), (1,−1,0,0), (0,0,1,1):
/// MᵀM = 2I, and e = 0.1·(0, 0, 1, −1) ⟂ every column, ‖e‖² = 0.02. f = 2‖z − z_u‖² + 0.02 is
/// separable, so its minimiser over the box is the projection of z_u: with z_u = (1.5, −0.4, −2),
/// z* = (1, −0.4, −1) and f* = 2(0.5² + 0 + 1²) + 0.02 = 2.52.
std::unique_ptr<LinearLsq> ConvexSeparableActive() {
  RowMajor M(4, 3);
  M << 1, 1, 0, 1, -1, 0, 0, 0, 1, 0, 0, 1;
  return std::make_unique<LinearLsq>(M, Vec({1.5, -0.4, -2}), 0.1 * Vec({0, 0, 1, -1}),
                                     Eigen::VectorXd::Constant(3, -1), Eigen::VectorXd::Constant(3, 1));
}

/// (b2) active bound, coupled (the optimum is NOT the projection of z_u). The coupled M, z_u =
/// (1.5, −0.2, 0.3), box [−1, 1]³. Guess z₁ = 1 active, z₂, z₃ free: with d = z − z_u, d₁ = −0.5,
/// rows 2, 3 of MᵀM d = 0 give d₁ + 3d₂ + d₃ = 0, d₂ + 2d₃ = 0 ⇒ d₃ = d₁/5 = −0.1, d₂ = −2d₁/5 = 0.2,
/// so z* = (1, 0, 0.2) (inside for z₂, z₃). KKT: ∇f = 2MᵀM d = 2(2d₁ + d₂, 0, 0) = (−1.6, 0, 0): the
/// only non-zero component pushes z₁ up against its upper bound (multiplier 1.6 > 0), so z* is the
/// KKT point of a strictly convex problem, the unique minimiser. f* = dᵀMᵀM d + ‖e‖² = 0.4 + 0.08 = 0.48.
std::unique_ptr<LinearLsq> ConvexCoupledActive() {
  return std::make_unique<LinearLsq>(CoupledM(), Vec({1.5, -0.2, 0.3}), CoupledE(), Eigen::VectorXd::Constant(3, -1),
                                     Eigen::VectorXd::Constant(3, 1));
}

/// (b3) a fixed variable: problem (a) with z₃ ∈ [0, 0]. With d₃ = −0.5 fixed, rows 1, 2 of MᵀM d = 0:
/// 2d₁ + d₂ = 0, d₁ + 3d₂ + d₃ = 0 ⇒ d₁ = d₃/5 = −0.1, d₂ = 0.2: z* = (0.2, 0, 0), and
/// f* = dᵀMᵀM d + 0.08 = (−0.5)·(d₂ + 2d₃) + 0.08 = 0.4 + 0.08 = 0.48.
std::unique_ptr<LinearLsq> ConvexFixedVariable() {
  return std::make_unique<LinearLsq>(CoupledM(), Vec({0.3, -0.2, 0.5}), CoupledE(), Vec({-1, -1, 0}), Vec({1, 1, 0}));
}

/// (c) Rosenbrock in residual form r = [10(z₂ − z₁²), 1 − z₁]: f = 100(z₂ − z₁²)² + (1 − z₁)² ≥ 0.
///   J = [−20z₁ 10; −1 0],  ∇²f = [1200z₁² − 400z₂ + 2, −400z₁; −400z₁, 200].
class Rosenbrock final : public SumOfSquaresNlp {
 public:
  Rosenbrock(Eigen::VectorXd lower, Eigen::VectorXd upper)
      : SumOfSquaresNlp(2, 2, std::move(lower), std::move(upper)) {}
  void Hessian(const double* z, double* H) override {
    H[0] = 1200 * z[0] * z[0] - 400 * z[1] + 2;
    H[1] = H[2] = -400 * z[0];
    H[3] = 200;
  }

 private:
  void Eval(const double* z, double* r, double* J) const override {
    r[0] = 10 * (z[1] - z[0] * z[0]);
    r[1] = 1 - z[0];
    if (J != nullptr) {
      J[0] = -20 * z[0];
      J[1] = 10;
      J[2] = -1;
      J[3] = 0;
    }
  }
};
/// (c1) box [−2, 2]² contains the unconstrained minimiser (1, 1) with f = 0 (both residuals zero).
std::unique_ptr<Rosenbrock> RosenbrockInterior() {
  return std::make_unique<Rosenbrock>(Eigen::VectorXd::Constant(2, -2), Eigen::VectorXd::Constant(2, 2));
}
/// (c2) z₁ ≤ 0.5: f ≥ (1 − z₁)² ≥ 0.25, with equality only at z₁ = 0.5, z₂ = z₁² = 0.25 (inside
/// [−2, 2]): z* = (0.5, 0.25), f* = 0.25, upper bound of z₁ active (∂f/∂z₁ = −2(1 − 0.5) = −1 < 0).
std::unique_ptr<Rosenbrock> RosenbrockActive() { return std::make_unique<Rosenbrock>(Vec({-2, -2}), Vec({0.5, 2})); }

/// (d) shaped like the MPC (N = 10, single shooting over U, box on u): a scalar stable linear model
/// x(k+1) = a x(k) + b u(k) with equilibrium x̄ = b ū / (1 − a), cost (as eq. mpc:costfunction)
///   f = Σ_{i=0}^{N−1} [ (x(i) − x̄)² + R (u(i) − ū)² ] + p (x(N) − x̄)²,
/// residuals √R (u(i) − ū), i = 0..N−1; (x(i) − x̄), i = 1..N−1; √p (x(N) − x̄); the i = 0 state term
/// is constant_cost(). ∂x(i)/∂u(j) = a^{i−1−j} b for j < i. Linear residuals: ∇²f = 2JᵀJ exactly.
class LinearMpc final : public SumOfSquaresNlp {
 public:
  static constexpr int kN = 10;
  static constexpr double kA = 0.9, kB = 0.2, kR = 5.0, kP = 10.0;
  LinearMpc(double u_bar, double x0)
      : SumOfSquaresNlp(kN, 2 * kN, Eigen::VectorXd::Constant(kN, -1), Eigen::VectorXd::Constant(kN, 1)),
        u_bar_(u_bar),
        x_bar_(kB * u_bar / (1 - kA)),
        x0_(x0) {}
  double constant_cost() const override { return (x0_ - x_bar_) * (x0_ - x_bar_); }
  void Hessian(const double* z, double* H) override {  // exact 2JᵀJ: r is affine (J does not depend on z)
    Eval(z, r_.data(), J_.data());
    Eigen::Map<RowMajor>(H, kN, kN) = 2.0 * J_.transpose() * J_;
  }
  double x_bar() const { return x_bar_; }
  double x0() const { return x0_; }
  /// The receding-horizon move: x(0) ← a x(0) + b u(0) (the plant follows the model exactly).
  void Advance(double u0) { x0_ = kA * x0_ + kB * u0; }

 private:
  void Eval(const double* z, double* r, double* J) const override {
    const double sr = std::sqrt(kR), sp = std::sqrt(kP);
    double x = x0_;
    for (int i = 0; i < kN; ++i) {
      r[i] = sr * (z[i] - u_bar_);
      x = kA * x + kB * z[i];  // x(i+1)
      r[kN + i] = (i + 1 < kN ? 1.0 : sp) * (x - x_bar_);
    }
    if (J != nullptr) {
      Eigen::Map<RowMajor> Jm(J, 2 * kN, kN);
      Jm.setZero();
      for (int i = 0; i < kN; ++i) {
        Jm(i, i) = sr;
        const double w = i + 1 < kN ? 1.0 : sp;
        for (int j = 0; j <= i; ++j) Jm(kN + i, j) = w * std::pow(kA, i - j) * kB;  // ∂x(i+1)/∂u(j)
      }
    }
  }
  double u_bar_, x_bar_, x0_;
  Eigen::VectorXd r_ = Eigen::VectorXd(2 * kN);
  RowMajor J_ = RowMajor(2 * kN, kN);
};
/// (d1) ū = 0.25 (x̄ = 0.5), x(0) = 0: the unconstrained minimiser of this convex quadratic solves the
/// linear least-squares problem min ‖J U + r(0)‖², computed exactly below by QR; the test checks it
/// lies strictly inside the box, so it is the constrained optimum too.
std::unique_ptr<LinearMpc> LinearMpcInterior() { return std::make_unique<LinearMpc>(0.25, 0.0); }
/// (d2) saturation: ū = 1.5 > u_max = 1 (x̄ = 3), x(0) = 0. For any U in the box,
/// x(i) ≤ b(1 − aⁱ)/(1 − a) < x̄ and u(i) − ū < 0, so every term of
///   ∂f/∂u(j) = 2R(u(j) − ū) + Σ_{i>j} 2 w_i (x(i) − x̄) a^{i−1−j} b
/// is negative: f decreases in every u(j) on the whole box, and the minimiser is U* = u_max = 1
/// (all ten upper bounds active).
std::unique_ptr<LinearMpc> LinearMpcSaturated() { return std::make_unique<LinearMpc>(1.5, 0.0); }

/// The exact minimiser of a problem with affine residuals: z = argmin ‖r(0) + J z‖² (QR).
Eigen::VectorXd AffineLeastSquaresMinimiser(SumOfSquaresNlp& nlp) {
  const int n = nlp.num_variables(), m = nlp.num_residuals();
  const Eigen::VectorXd zero = Eigen::VectorXd::Zero(n);
  Eigen::VectorXd r0(m);
  RowMajor J(m, n);
  nlp.Residuals(zero.data(), r0.data(), J.data());
  return Eigen::MatrixXd(J).colPivHouseholderQr().solve(-r0);
}

/// (e) the MPC itself: MpcProblem (single shooting on the LSTM, eqs. mpc:fist_mpc–mpc:costfunction)
/// on the certified fixture model, the paper's tuning (N = 10, Q = I, R = 5, u ∈ [−1, 1]; docs/paper-notes.md#mpc-paper-test),
/// steering from the equilibrium of one pH set-point to that of another. Its optimum has no closed
/// form: the reference is the best of tight solves by every plugin, checked to be a KKT point.
class ForwardingNlp final : public CountedNlp {
 public:
  explicit ForwardingNlp(MpcNlp& inner) : inner_(inner) {}
  int num_variables() const override { return inner_.num_variables(); }
  int num_residuals() const override { return inner_.num_residuals(); }
  const Eigen::VectorXd& lower() const override { return inner_.lower(); }
  const Eigen::VectorXd& upper() const override { return inner_.upper(); }
  double constant_cost() const override { return inner_.constant_cost(); }
  double Cost(const double* z, double* gradient) override {
    ++calls;
    return inner_.Cost(z, gradient);
  }
  void Residuals(const double* z, double* r, double* J) override {
    ++calls;
    inner_.Residuals(z, r, J);
  }
  void Hessian(const double* z, double* H) override { inner_.Hessian(z, H); }
  // GaussNewtonHessian: the base's 2JᵀJ through Residuals (counted), as MpcProblem has none.

 private:
  MpcNlp& inner_;
};

const LstmModelFile& Fixture() { return test::PhLstmFixture(); }
using test::NormalizedPh;

std::unique_ptr<MpcProblem> FixtureProblem(double from_ph, double to_ph) {
  const LstmModel& m = Fixture().model;
  MpcSettings s;  // the paper's defaults
  EXPECT_EQ(s.Complete(m), "");
  const TerminalWeight w = ComputeTerminalWeight(Certify(m).A_delta, 1.0);  // q = λ_max(I) = 1
  auto p = std::make_unique<MpcProblem>(m, s, w);
  p->SetTarget(ComputeEquilibrium(m, Eigen::VectorXd::Constant(1, NormalizedPh(to_ph)), s.u_min, s.u_max));
  p->SetInitialState(ComputeEquilibrium(m, Eigen::VectorXd::Constant(1, NormalizedPh(from_ph)), s.u_min, s.u_max).chi);
  return p;
}

/// ‖Π(z − ∇f(z)) − z‖∞: zero exactly at a KKT point of the box-constrained problem.
double KktResidual(MpcNlp& nlp, const Eigen::VectorXd& z) {
  Eigen::VectorXd g(z.size());
  nlp.Cost(z.data(), g.data());
  return ((z - g).cwiseMax(nlp.lower()).cwiseMin(nlp.upper()) - z).lpNorm<Eigen::Infinity>();
}

// ---- the solvers under test -------------------------------------------------------------------------

struct SolverCase {
  std::string plugin;
  std::map<std::string, std::string> options;
  std::string label;  ///< for test names
};
// Printed by GoogleTest (and so in ctest's test list) instead of the struct's raw bytes.
void PrintTo(const SolverCase& c, std::ostream* os) { *os << c.label; }

RawValue Text(const std::string& v) {
  RawValue r;
  r.text = v;
  r.location = "test";
  return r;
}

std::unique_ptr<MpcSolver> MakeSolver(const std::string& plugin, const std::map<std::string, std::string>& options) {
  std::map<std::string, RawValue> raw;
  for (const auto& [k, v] : options) raw[k] = Text(v);
  const PluginDescriptor& d = test::BuildRegistry().Descriptor(PluginCategory::kMpcSolver, plugin);
  return test::BuildRegistry().Create<MpcSolver>(plugin, ParseOptions(d.options, raw, "mpc_solvers." + plugin));
}

/// Every mpc_solver plugin of the build with its defaults, and ipopt and projected_newton once per Hessian option.
std::vector<SolverCase> AllSolverCases() {
  std::vector<SolverCase> cases;
  for (const std::string& name : test::BuildRegistry().Names(PluginCategory::kMpcSolver)) {
    if (name == "ipopt") {
      for (const char* h : {"exact", "gauss_newton", "lbfgs"})
        cases.push_back({name, {{"hessian", h}}, name + "_" + h});
    } else if (name == "projected_newton") {
      for (const char* h : {"gauss_newton", "exact"})
        cases.push_back({name, {{"hessian", h}}, name + "_" + h});
    } else {
      cases.push_back({name, {}, name});
    }
  }
  return cases;
}

/// A budget with room: the accuracy tests must not be limited by it.
MpcSolverBudget Roomy() {
  MpcSolverBudget b;
  b.max_iterations = 500;
  b.max_time_s = 10.0;
  b.tolerance = 1e-10;
  return b;
}

class MpcSolverConformance : public ::testing::TestWithParam<SolverCase> {
 protected:
  void SetUp() override { solver_ = MakeSolver(GetParam().plugin, GetParam().options); }

  /// Solves from z0 and checks the seam's promises that hold for every outcome.
  MpcSolveResult Run(CountedNlp& nlp, const Eigen::VectorXd& z0, const MpcSolverBudget& budget = Roomy()) {
    MpcSolveResult r;
    nlp.calls = 0;
    EXPECT_NO_THROW(solver_->Solve(nlp, z0, budget, &r));
    EXPECT_EQ(r.z.size(), nlp.num_variables()) << r.message;
    EXPECT_TRUE(r.z.allFinite()) << r.message;
    EXPECT_TRUE((r.z.array() >= nlp.lower().array()).all() && (r.z.array() <= nlp.upper().array()).all())
        << "final point outside the bounds: " << r.z.transpose();
    // Every evaluation the solver made is counted (a Gauss–Newton Hessian is one residual
    // evaluation); Solve() adds one Cost() for the objective.
    EXPECT_EQ(r.cost_evaluations + 1, nlp.calls);
    EXPECT_GE(r.iterations, 0);
    EXPECT_GE(r.solve_time_s, 0.0);
    EXPECT_FALSE(r.message.empty()) << "every outcome carries a message";
    return r;
  }

  /// Solves and checks the optimum: usable, ‖z − z*‖∞ ≤ z_tol, |f − f*| ≤ f_tol.
  void ExpectOptimum(CountedNlp& nlp, const Eigen::VectorXd& z0, const Eigen::VectorXd& z_star, double f_star,
                     double z_tol, double f_tol) {
    const MpcSolveResult r = Run(nlp, z0);
    EXPECT_TRUE(r.usable()) << ToString(r.status) << ": " << r.message;
    EXPECT_LE((r.z - z_star).lpNorm<Eigen::Infinity>(), z_tol)
        << "z = " << r.z.transpose() << ", expected " << z_star.transpose() << " (" << r.message << ")";
    EXPECT_NEAR(r.objective, f_star, f_tol) << r.message;
    // The objective is the NLP's own f at the returned point.
    EXPECT_DOUBLE_EQ(r.objective, nlp.Cost(r.z.data(), nullptr));
  }

  std::unique_ptr<MpcSolver> solver_;
};

// Tolerances: the convex problems are well conditioned (eigenvalues of MᵀM in [1, 4]), so a solver
// that converged to 1e-10 is within 1e-6 of z*; Rosenbrock's valley is ill-conditioned (condition
// number ~2500 at (1, 1)), hence 1e-5 there.
constexpr double kZTol = 1e-6, kFTol = 1e-8, kZTolRosenbrock = 1e-5;

TEST_P(MpcSolverConformance, ConvexInteriorOptimum) {
  auto nlp = ConvexInterior();
  ExpectOptimum(*nlp, Eigen::VectorXd::Zero(3), Vec({0.3, -0.2, 0.5}), 0.08, kZTol, kFTol);
}

TEST_P(MpcSolverConformance, ConvexActiveBoundsSeparableIsProjection) {
  auto nlp = ConvexSeparableActive();
  ExpectOptimum(*nlp, Eigen::VectorXd::Zero(3), Vec({1, -0.4, -1}), 2.52, kZTol, kFTol);
}

TEST_P(MpcSolverConformance, ConvexActiveBoundCoupled) {
  auto nlp = ConvexCoupledActive();
  ExpectOptimum(*nlp, Eigen::VectorXd::Zero(3), Vec({1, 0, 0.2}), 0.48, kZTol, kFTol);
}

TEST_P(MpcSolverConformance, FixedVariable) {
  auto nlp = ConvexFixedVariable();
  ExpectOptimum(*nlp, Vec({0.5, 0.5, 0.7}), Vec({0.2, 0, 0}), 0.48, kZTol, kFTol);
}

TEST_P(MpcSolverConformance, RosenbrockInteriorOptimum) {
  auto nlp = RosenbrockInterior();
  ExpectOptimum(*nlp, Vec({-1.2, 1}), Vec({1, 1}), 0.0, kZTolRosenbrock, kFTol);
}

TEST_P(MpcSolverConformance, RosenbrockActiveBound) {
  auto nlp = RosenbrockActive();
  ExpectOptimum(*nlp, Vec({-1.2, 1}), Vec({0.5, 0.25}), 0.25, kZTolRosenbrock, kFTol);
}

TEST_P(MpcSolverConformance, MpcShapedInterior) {
  auto nlp = LinearMpcInterior();
  const Eigen::VectorXd z_star = AffineLeastSquaresMinimiser(*nlp);
  ASSERT_LT(z_star.lpNorm<Eigen::Infinity>(), 0.99) << "the reference must be interior: " << z_star.transpose();
  const double f_star = nlp->Cost(z_star.data(), nullptr);
  ExpectOptimum(*nlp, Eigen::VectorXd::Zero(LinearMpc::kN), z_star, f_star, kZTol, kFTol * (1 + f_star));
}

TEST_P(MpcSolverConformance, MpcShapedSaturated) {
  auto nlp = LinearMpcSaturated();
  const Eigen::VectorXd z_star = Eigen::VectorXd::Ones(LinearMpc::kN);
  const double f_star = nlp->Cost(z_star.data(), nullptr);
  ExpectOptimum(*nlp, Eigen::VectorXd::Zero(LinearMpc::kN), z_star, f_star, kZTol, kFTol * (1 + f_star));
}

/// The MPC on the fixture: the best (lowest f) of tight solves by every plugin configuration,
/// from the equilibrium input plan ū, checked to be a KKT point.
struct MpcReference {
  Eigen::VectorXd z, u_bar_plan;
  double f = 0, kkt = 0;
  std::string by;
};
const MpcReference& FixtureReference(double from_ph, double to_ph) {
  static std::map<std::pair<double, double>, MpcReference> cache;
  auto it = cache.find({from_ph, to_ph});
  if (it != cache.end()) return it->second;
  MpcReference ref;
  ref.f = std::numeric_limits<double>::infinity();
  auto p = FixtureProblem(from_ph, to_ph);
  const LstmModel& m = Fixture().model;
  MpcSettings s;
  s.Complete(m);
  ref.u_bar_plan = Eigen::VectorXd::Constant(
      p->num_variables(),
      ComputeEquilibrium(m, Eigen::VectorXd::Constant(1, NormalizedPh(to_ph)), s.u_min, s.u_max).u[0]);
  MpcSolverBudget tight;
  tight.max_iterations = 5000;
  tight.max_time_s = 30;
  tight.tolerance = 1e-13;
  for (const SolverCase& c : AllSolverCases()) {
    MpcSolveResult r;
    MakeSolver(c.plugin, c.options)->Solve(*p, ref.u_bar_plan, tight, &r);
    if (r.z.size() == p->num_variables() && std::isfinite(r.objective) && r.objective < ref.f) {
      ref.f = r.objective;
      ref.z = r.z;
      ref.by = c.label + " (" + ToString(r.status) + ")";
    }
  }
  ref.kkt = KktResidual(*p, ref.z);
  return cache[{from_ph, to_ph}] = ref;
}

/// Solves the fixture MPC with the scenario's default budget (tolerance 1e-8) from the plan ū and
/// compares with the reference.
void ExpectFixtureOptimum(MpcSolver& solver, double from_ph, double to_ph, double z_tol, double f_rel_tol,
                          int* active_bounds) {
  const MpcReference& ref = FixtureReference(from_ph, to_ph);
  ASSERT_EQ(ref.z.size(), 10) << "no reference solve succeeded";
  // The floor of a solve in double precision: a solver stopping on f (≈ 3..30, resolution ~1e-15)
  // leaves |∇f| ~ sqrt(λ·ε·f) ~ 1e-7 on the free inputs.
  EXPECT_LT(ref.kkt, 1e-6) << "the reference (" << ref.by << ") is not a KKT point";
  auto p = FixtureProblem(from_ph, to_ph);
  ForwardingNlp nlp(*p);
  MpcSolverBudget budget;
  budget.max_time_s = 10;  // room on a loaded machine; the default 200 iterations and 1e-8 stay
  MpcSolveResult r;
  solver.Solve(nlp, ref.u_bar_plan, budget, &r);
  EXPECT_TRUE(r.usable()) << ToString(r.status) << ": " << r.message;
  EXPECT_EQ(r.cost_evaluations + 1, nlp.calls);
  EXPECT_LE((r.z - ref.z).lpNorm<Eigen::Infinity>(), z_tol)
      << "z = " << r.z.transpose() << "\nreference (" << ref.by << ") " << ref.z.transpose() << "\n"
      << r.message;
  EXPECT_LE(r.objective - ref.f, f_rel_tol * (1 + ref.f)) << r.message;
  EXPECT_GE(r.objective - ref.f, -1e-12 * (1 + ref.f)) << "below the reference: the reference is not the best";
  *active_bounds = 0;
  for (int i = 0; i < ref.z.size(); ++i) {
    if (ref.z[i] == p->lower()[i] || ref.z[i] == p->upper()[i]) ++*active_bounds;
  }
  std::printf(
      "  %s pH %.1f -> %.1f: %s, %d iterations, %d evaluations, f = %.12g (reference %.12g by %s), "
      "|z - z_ref| = %.1e, %d active bounds [%s]\n",
      ::testing::UnitTest::GetInstance()->current_test_info()->name(), from_ph, to_ph, ToString(r.status), r.iterations,
      r.cost_evaluations, r.objective, ref.f, ref.by.c_str(), (r.z - ref.z).lpNorm<Eigen::Infinity>(), *active_bounds,
      r.message.c_str());
}

TEST_P(MpcSolverConformance, FixtureMpcSetPointInsideTheRange) {
  int active = 0;
  ExpectFixtureOptimum(*solver_, 7.0, 7.5, 1e-4, 1e-8, &active);
  EXPECT_EQ(active, 0) << "this set-point change should not saturate the input";
}

TEST_P(MpcSolverConformance, FixtureMpcSetPointNeedingSaturation) {
  int active = 0;
  ExpectFixtureOptimum(*solver_, 6.0, 8.0, 1e-4, 1e-8, &active);
  EXPECT_GE(active, 1) << "this set-point change should saturate the input";
}

TEST_P(MpcSolverConformance, StartOutsideBoundsIsProjected) {
  auto nlp = ConvexInterior();
  ExpectOptimum(*nlp, Vec({5, -7, 3}), Vec({0.3, -0.2, 0.5}), 0.08, kZTol, kFTol);
}

TEST_P(MpcSolverConformance, WrongSizeStartIsInvalidInput) {
  auto nlp = ConvexInterior();
  MpcSolveResult r;
  ASSERT_NO_THROW(solver_->Solve(*nlp, Eigen::VectorXd::Zero(2), Roomy(), &r));
  EXPECT_EQ(r.status, MpcSolveStatus::kInvalidInput);
  EXPECT_NE(r.message.find("2 entries"), std::string::npos) << r.message;
  EXPECT_NE(r.message.find("3 variables"), std::string::npos) << r.message;
  EXPECT_EQ(nlp->calls, 0) << "nothing may be evaluated for an invalid input";
  EXPECT_FALSE(r.usable());
}

TEST_P(MpcSolverConformance, NonFiniteStartIsInvalidInput) {
  auto nlp = ConvexInterior();
  MpcSolveResult r;
  ASSERT_NO_THROW(solver_->Solve(*nlp, Vec({0, kNaN, 0}), Roomy(), &r));
  EXPECT_EQ(r.status, MpcSolveStatus::kInvalidInput);
  EXPECT_NE(r.message.find("entry 1"), std::string::npos) << r.message;
  EXPECT_NE(r.message.find("not finite"), std::string::npos) << r.message;
  EXPECT_EQ(nlp->calls, 0);
}

TEST_P(MpcSolverConformance, WarmStartAtOptimumConvergesInFewIterations) {
  // Interior and active-bound optima: a plan that is already optimal must be confirmed quickly.
  // NLopt counts gradient evaluations, the others iterations; 5 leaves room for Ipopt's barrier
  // parameter to be driven down from mu_init.
  constexpr int kMaxIterations = 5;
  std::printf("  %s warm start at the optimum, iterations:", GetParam().label.c_str());
  {
    auto nlp = ConvexInterior();
    const MpcSolveResult r = Run(*nlp, Vec({0.3, -0.2, 0.5}));
    std::printf(" interior %d", r.iterations);
    EXPECT_TRUE(r.usable()) << r.message;
    EXPECT_LE(r.iterations, kMaxIterations) << r.message;
    EXPECT_LE((r.z - Vec({0.3, -0.2, 0.5})).lpNorm<Eigen::Infinity>(), kZTol);
  }
  {
    auto nlp = ConvexCoupledActive();
    const MpcSolveResult r = Run(*nlp, Vec({1, 0, 0.2}));
    std::printf(", coupled active bound %d", r.iterations);
    EXPECT_TRUE(r.usable()) << r.message;
    EXPECT_LE(r.iterations, kMaxIterations) << r.message;
    EXPECT_LE((r.z - Vec({1, 0, 0.2})).lpNorm<Eigen::Infinity>(), kZTol);
  }
  {
    auto nlp = LinearMpcSaturated();
    const Eigen::VectorXd z_star = Eigen::VectorXd::Ones(LinearMpc::kN);
    const MpcSolveResult r = Run(*nlp, z_star);
    std::printf(", saturated MPC %d\n", r.iterations);
    EXPECT_TRUE(r.usable()) << r.message;
    EXPECT_LE(r.iterations, kMaxIterations) << r.message;
    EXPECT_LE((r.z - z_star).lpNorm<Eigen::Infinity>(), kZTol);
  }
}

TEST_P(MpcSolverConformance, OneIterationBudgetIsIterationLimit) {
  auto nlp = RosenbrockInterior();
  MpcSolverBudget budget = Roomy();
  budget.max_iterations = 1;
  const MpcSolveResult r = Run(*nlp, Vec({-1.2, 1}), budget);
  // One iteration cannot reach (1, 1) from (−1.2, 1).
  EXPECT_EQ(r.status, MpcSolveStatus::kIterationLimit) << ToString(r.status) << ": " << r.message;
  EXPECT_LE(r.iterations, 1);
}

TEST_P(MpcSolverConformance, OneIterationBudgetAtTheOptimumIsSolvedOrIterationLimit) {
  auto nlp = ConvexInterior();
  MpcSolverBudget budget = Roomy();
  budget.max_iterations = 1;
  const MpcSolveResult r = Run(*nlp, Vec({0.3, -0.2, 0.5}), budget);
  EXPECT_TRUE(r.status == MpcSolveStatus::kSolved || r.status == MpcSolveStatus::kAcceptable ||
              r.status == MpcSolveStatus::kIterationLimit)
      << ToString(r.status) << ": " << r.message;
  EXPECT_LE((r.z - Vec({0.3, -0.2, 0.5})).lpNorm<Eigen::Infinity>(), 1e-4) << "one step from the optimum";
}

TEST_P(MpcSolverConformance, MicrosecondTimeLimitIsHandled) {
  auto nlp = LinearMpcInterior();
  MpcSolverBudget budget = Roomy();
  budget.max_time_s = 1e-6;
  const MpcSolveResult r = Run(*nlp, Eigen::VectorXd::Zero(LinearMpc::kN), budget);
  std::printf("  %s, max_time_s = 1e-6: %s after %d iterations, %.3f ms (%s)\n", GetParam().label.c_str(),
              ToString(r.status), r.iterations, 1e3 * r.solve_time_s, r.message.c_str());
  EXPECT_TRUE(r.status == MpcSolveStatus::kTimeLimit || r.usable()) << ToString(r.status) << ": " << r.message;
  if (r.usable()) {
    const Eigen::VectorXd z_star = AffineLeastSquaresMinimiser(*nlp);
    EXPECT_LE((r.z - z_star).lpNorm<Eigen::Infinity>(), kZTol) << "a usable point must be the optimum";
  }
}

/// Throws from Cost/Residuals after `good_calls` evaluations (an NLP bug or an InputError deep down).
class ThrowingNlp final : public SumOfSquaresNlp {
 public:
  explicit ThrowingNlp(int good_calls)
      : SumOfSquaresNlp(3, 5, Eigen::VectorXd::Constant(3, -1), Eigen::VectorXd::Constant(3, 1)),
        inner_(ConvexInterior()),
        good_calls_(good_calls) {}
  void Hessian(const double* z, double* H) override { inner_->Hessian(z, H); }

 private:
  void Eval(const double* z, double* r, double* J) const override {
    if (calls > good_calls_) throw std::runtime_error("model evaluation failed on purpose");
    inner_->Residuals(z, r, J);
  }
  std::unique_ptr<LinearLsq> inner_;
  int good_calls_;
};

TEST_P(MpcSolverConformance, ExceptionFromTheNlpIsFailedWithItsMessage) {
  ThrowingNlp nlp(2);
  MpcSolveResult r;
  // Solve()'s own re-evaluation of f throws too; the solver's exception is the one reported.
  ASSERT_NO_THROW(solver_->Solve(nlp, Eigen::VectorXd::Zero(3), Roomy(), &r));
  EXPECT_EQ(r.status, MpcSolveStatus::kFailed) << r.message;
  EXPECT_NE(r.message.find("model evaluation failed on purpose"), std::string::npos) << r.message;
  EXPECT_TRUE(r.z.allFinite());
}

/// f = NaN everywhere: no solver may report that as usable, or crash.
class NanNlp final : public SumOfSquaresNlp {
 public:
  NanNlp() : SumOfSquaresNlp(3, 5, Eigen::VectorXd::Constant(3, -1), Eigen::VectorXd::Constant(3, 1)) {}
  void Hessian(const double*, double* H) override { std::fill_n(H, 9, kNaN); }

 private:
  void Eval(const double*, double* r, double* J) const override {
    std::fill_n(r, 5, kNaN);
    if (J != nullptr) std::fill_n(J, 15, kNaN);
  }
};

TEST_P(MpcSolverConformance, NonFiniteCostIsNotUsable) {
  NanNlp nlp;
  MpcSolveResult r;
  ASSERT_NO_THROW(solver_->Solve(nlp, Eigen::VectorXd::Zero(3), Roomy(), &r));
  std::printf("  %s, f = NaN: %s (%s)\n", GetParam().label.c_str(), ToString(r.status), r.message.c_str());
  EXPECT_FALSE(r.usable()) << ToString(r.status) << ": " << r.message;
  EXPECT_TRUE(r.z.allFinite());
}

TEST_P(MpcSolverConformance, ReusedInstanceIsDeterministic) {
  // One plugin instance solves different problems (sizes 3, 2, 10) in turn; repeating a solve gives
  // the same point bit for bit (the instance keeps no state that changes the answer).
  auto a = ConvexCoupledActive();
  auto c = RosenbrockActive();
  auto d = LinearMpcSaturated();
  const MpcSolveResult first = Run(*a, Eigen::VectorXd::Zero(3));
  Run(*c, Vec({-1.2, 1}));
  Run(*d, Eigen::VectorXd::Zero(LinearMpc::kN));
  const MpcSolveResult again = Run(*a, Eigen::VectorXd::Zero(3));
  EXPECT_EQ(first.status, again.status);
  EXPECT_EQ(first.iterations, again.iterations);
  EXPECT_EQ(first.z, again.z);
}

TEST_P(MpcSolverConformance, UnknownOptionIsTheRegistrysError) {
  try {
    MakeSolver(GetParam().plugin, {{"no_such_option", "1"}});
    FAIL() << "an unknown option was accepted";
  } catch (const InputError& e) {
    const std::string msg = e.what();
    EXPECT_NE(msg.find("unknown key 'mpc_solvers." + GetParam().plugin + ".no_such_option'"), std::string::npos) << msg;
    EXPECT_NE(msg.find("allowed:"), std::string::npos) << msg;
  }
}

std::string CaseName(const ::testing::TestParamInfo<SolverCase>& info) { return info.param.label; }

INSTANTIATE_TEST_SUITE_P(Plugins, MpcSolverConformance, ::testing::ValuesIn(AllSolverCases()), CaseName);
GTEST_ALLOW_UNINSTANTIATED_PARAMETERIZED_TEST(MpcSolverConformance);

TEST(MpcSolverPlugins, InTreePluginsAreBuilt) {
  // The suite above is only as good as the set of plugins it finds.
  const std::vector<std::string> names = test::BuildRegistry().Names(PluginCategory::kMpcSolver);
  for (const char* expected : {"ceres", "ipopt", "nlopt", "projected_newton"}) {
    EXPECT_NE(std::find(names.begin(), names.end(), expected), names.end())
        << "mpc_solver plugin " << expected
        << " not built; load errors: " << ::testing::PrintToString(test::BuildRegistry().load_errors());
  }
}

// ---- the receding horizon on the fixture (MpcController, framework/src/mpc_controller.cpp) -----------

struct ClosedLoopStats {
  int solves = 0, iterations = 0, fallbacks = 0;
  std::vector<double> solve_times_s, iterations_per_solve;
  double sum_objective = 0;
  std::string first_failure;
};

/// The paper's set-point sequence after the start at pH 7 (docs/paper-notes.md#mpc-paper-test: 8, 6.5, 6, 7.5), `steps` samples
/// each, the LSTM itself as the plant (χ(k+1) = f(χ(k), u(k)), so the state is known exactly). Every
/// solve is warm-started by the controller from the shifted previous plan.
ClosedLoopStats ClosedLoop(MpcSolver& solver, const MpcSolverBudget& budget, int steps) {
  const LstmModel& m = Fixture().model;
  MpcController controller(m, Certify(m), MpcSettings{}, &solver, budget);
  MpcSettings s;
  s.Complete(m);
  Eigen::VectorXd chi = ComputeEquilibrium(m, Eigen::VectorXd::Constant(1, NormalizedPh(7.0)), s.u_min, s.u_max).chi;
  ClosedLoopStats stats;
  MpcStepRecord record;
  for (const double ph : {8.0, 6.5, 6.0, 7.5}) {
    controller.SetSetpoint(Eigen::VectorXd::Constant(1, NormalizedPh(ph)));
    for (int k = 0; k < steps; ++k) {
      controller.Step(chi, &record);
      ++stats.solves;
      stats.iterations += record.iterations;
      stats.iterations_per_solve.push_back(record.iterations);
      stats.solve_times_s.push_back(record.solve_time_s);
      stats.sum_objective += record.objective;
      if (record.fallback) {
        ++stats.fallbacks;
        if (stats.first_failure.empty()) stats.first_failure = ToString(record.status) + (": " + record.message);
      }
      m.StepState(chi, record.u, chi);
    }
  }
  return stats;
}

double Median(std::vector<double> v) {
  if (v.empty()) return kNaN;
  std::sort(v.begin(), v.end());
  const std::size_t h = v.size() / 2;
  return v.size() % 2 ? v[h] : 0.5 * (v[h - 1] + v[h]);
}

TEST_P(MpcSolverConformance, FixtureClosedLoopWarmStartsAreUsable) {
  // 4 set-point changes × 8 steps on the paper's MPC: each solve from the controller's shifted plan
  // must be usable (no fallback) with the scenario's default budget (time raised for loaded machines).
  MpcSolverBudget budget;
  budget.max_time_s = 10;
  const ClosedLoopStats st = ClosedLoop(*solver_, budget, 8);
  EXPECT_EQ(st.fallbacks, 0) << st.first_failure;
  std::printf("  %s: closed loop, %d solves, median %.0f iterations, median %.2f ms per solve\n",
              GetParam().label.c_str(), st.solves, Median(st.iterations_per_solve), 1e3 * Median(st.solve_times_s));
}

// ---- measurements (run with --gtest_also_run_disabled_tests; each prints its numbers) -------------

/// Warm starts as the controller makes them: a closed loop of the linear MPC (d) for 15 steps from
/// x(0) = −2 (saturating at first), each solve warm-started from the shifted previous plan
/// [u(1), …, u(N−1), u(N−1)], plus the three warm starts at a known optimum. Returns the total
/// iterations (and counts unusable solves).
int WarmStartWorkload(MpcSolver& solver, int* unusable, double* max_error) {
  MpcSolverBudget budget = Roomy();
  budget.tolerance = 1e-8;  // the scenario default
  int total = 0;
  *unusable = 0;
  *max_error = 0;
  MpcSolveResult r;
  for (const double u_bar : {0.25, 1.5}) {
    LinearMpc nlp(u_bar, -2.0);
    Eigen::VectorXd plan = Eigen::VectorXd::Zero(LinearMpc::kN);
    for (int k = 0; k < 15; ++k) {
      solver.Solve(nlp, plan, budget, &r);
      total += r.iterations;
      if (!r.usable()) ++*unusable;
      plan.head(LinearMpc::kN - 1) = r.z.tail(LinearMpc::kN - 1);
      plan[LinearMpc::kN - 1] = r.z[LinearMpc::kN - 1];
      nlp.Advance(r.z[0]);
    }
  }
  auto a = ConvexInterior();
  auto b = ConvexCoupledActive();
  auto d = LinearMpcSaturated();
  const std::pair<SumOfSquaresNlp*, Eigen::VectorXd> at_optimum[] = {
      {a.get(), Vec({0.3, -0.2, 0.5})}, {b.get(), Vec({1, 0, 0.2})}, {d.get(), Eigen::VectorXd::Ones(LinearMpc::kN)}};
  for (const auto& [nlp, z_star] : at_optimum) {
    solver.Solve(*nlp, z_star, budget, &r);
    total += r.iterations;
    if (!r.usable()) ++*unusable;
    *max_error = std::max(*max_error, (r.z - z_star).lpNorm<Eigen::Infinity>());
  }
  return total;
}

/// One row of the Ipopt warm-start table: the linear workload and the fixture's closed loop (15
/// steps per set-point, 60 solves).
void IpoptTuningRow(const std::map<std::string, std::string>& options, const char* label) {
  auto solver = MakeSolver("ipopt", options);
  int unusable;
  double err;
  const int it = WarmStartWorkload(*solver, &unusable, &err);
  MpcSolverBudget budget;
  budget.max_time_s = 10;
  const ClosedLoopStats st = ClosedLoop(*solver, budget, 15);
  double total_time = 0;
  for (double t : st.solve_times_s) total_time += t;
  std::printf("%-44s | %6d %3d %8.1e | %6d %4d %8.2f %14.9f\n", label, it, unusable, err, st.iterations, st.fallbacks,
              1e3 * total_time, st.sum_objective);
}

TEST(MpcSolverMeasurement, DISABLED_IpoptWarmStartTuning) {
  if (!test::BuildRegistry().Has(PluginCategory::kMpcSolver, "ipopt")) GTEST_SKIP() << "ipopt not built";
  std::printf("%-44s | %6s %3s %8s | %6s %4s %8s %14s\n", "ipopt options", "iters", "bad", "max_err", "iters", "fall",
              "time_ms", "sum J");
  for (const char* hessian : {"exact", "lbfgs"}) {
    IpoptTuningRow({{"hessian", hessian}, {"warm_start", "false"}}, (std::string(hessian) + " cold").c_str());
    for (const char* push : {"1e-2", "1e-4", "1e-6", "1e-8"}) {
      for (const char* mult : {"1e-3", "1e-6"}) {
        for (const char* mu : {"1e-1", "1e-2", "1e-4", "1e-6"}) {
          for (const char* strategy : {"monotone", "adaptive"}) {
            const std::string label =
                std::string(hessian) + " push " + push + " mult " + mult + " mu " + mu + " " + strategy;
            IpoptTuningRow({{"hessian", hessian},
                            {"warm_start_bound_push", push},
                            {"warm_start_mult_bound_push", mult},
                            {"mu_init", mu},
                            {"mu_strategy", strategy}},
                           label.c_str());
          }
        }
      }
    }
  }
}

TEST(MpcSolverMeasurement, DISABLED_IterationsAndSolveTimes) {
  // Per solver configuration and problem: 21 solves from the same start on one plugin instance
  // (the first included), median and minimum wall time of DoSolve, iterations (identical in every
  // repeat: the solvers are deterministic).
  constexpr int kRepeats = 21;
  struct Problem {
    const char* name;
    std::function<std::unique_ptr<MpcNlp>()> make;
    Eigen::VectorXd z0;
  };
  const Eigen::VectorXd zero3 = Eigen::VectorXd::Zero(3), zero10 = Eigen::VectorXd::Zero(10);
  const std::vector<Problem> problems = {
      {"a_convex_interior", [] { return std::unique_ptr<MpcNlp>(ConvexInterior()); }, zero3},
      {"b1_separable_active", [] { return std::unique_ptr<MpcNlp>(ConvexSeparableActive()); }, zero3},
      {"b2_coupled_active", [] { return std::unique_ptr<MpcNlp>(ConvexCoupledActive()); }, zero3},
      {"b3_fixed_variable", [] { return std::unique_ptr<MpcNlp>(ConvexFixedVariable()); }, Vec({0.5, 0.5, 0.7})},
      {"c1_rosenbrock", [] { return std::unique_ptr<MpcNlp>(RosenbrockInterior()); }, Vec({-1.2, 1})},
      {"c2_rosenbrock_active", [] { return std::unique_ptr<MpcNlp>(RosenbrockActive()); }, Vec({-1.2, 1})},
      {"d1_linear_mpc", [] { return std::unique_ptr<MpcNlp>(LinearMpcInterior()); }, zero10},
      {"d2_linear_mpc_saturated", [] { return std::unique_ptr<MpcNlp>(LinearMpcSaturated()); }, zero10},
      {"e1_lstm_mpc_7_to_7.5", [] { return std::unique_ptr<MpcNlp>(FixtureProblem(7.0, 7.5)); },
       FixtureReference(7.0, 7.5).u_bar_plan},
      {"e2_lstm_mpc_6_to_8", [] { return std::unique_ptr<MpcNlp>(FixtureProblem(6.0, 8.0)); },
       FixtureReference(6.0, 8.0).u_bar_plan},
  };
  std::printf("%-20s %-24s %6s %6s %10s %10s %7s %-18s\n", "solver", "problem", "iters", "evals", "median_ms", "min_ms",
              "mallocs", "status");
  for (const SolverCase& c : AllSolverCases()) {
    auto solver = MakeSolver(c.plugin, c.options);
    for (const Problem& pr : problems) {
      auto nlp = pr.make();
      std::vector<double> times;
      MpcSolveResult r;
      long allocations = 0;
      for (int k = 0; k < kRepeats; ++k) {
        const MpcSolverBudget budget;
        if (k == kRepeats - 1) {
          allocations = CountAllocations([&] { solver->Solve(*nlp, pr.z0, budget, &r); });
        } else {
          solver->Solve(*nlp, pr.z0, budget, &r);
        }
        times.push_back(r.solve_time_s);
      }
      std::printf("%-20s %-24s %6d %6d %10.3f %10.3f %7ld %-18s\n", c.label.c_str(), pr.name, r.iterations,
                  r.cost_evaluations, 1e3 * Median(times), 1e3 * *std::min_element(times.begin(), times.end()),
                  allocations, ToString(r.status));
    }
    MpcSolverBudget budget;
    budget.max_time_s = 10;
    const ClosedLoopStats st = ClosedLoop(*solver, budget, 15);
    std::printf("%-20s %-24s %6.0f %6s %10.3f %10.3f fallbacks %d\n", c.label.c_str(), "closed_loop_60_steps",
                Median(st.iterations_per_solve), "-", 1e3 * Median(st.solve_times_s),
                1e3 * *std::min_element(st.solve_times_s.begin(), st.solve_times_s.end()), st.fallbacks);
  }
}

// ---- plugin-specific options ------------------------------------------------------------------------

TEST(MpcSolverNlopt, EveryAllowedAlgorithmSolvesTheConvexProblems) {
  if (!test::BuildRegistry().Has(PluginCategory::kMpcSolver, "nlopt")) GTEST_SKIP() << "nlopt not built";
  const PluginDescriptor& d = test::BuildRegistry().Descriptor(PluginCategory::kMpcSolver, "nlopt");
  const auto spec =
      std::find_if(d.options.begin(), d.options.end(), [](const OptionSpec& o) { return o.name == "algorithm"; });
  ASSERT_NE(spec, d.options.end());
  ASSERT_GE(spec->choices.size(), 5u);
  MpcSolverBudget budget = Roomy();
  budget.max_iterations = 5000;  // MMA/CCSAQ converge slowly, counted in evaluations
  for (const std::string& algorithm : spec->choices) {
    auto solver = MakeSolver("nlopt", {{"algorithm", algorithm}});
    auto interior = ConvexInterior();
    auto active = ConvexCoupledActive();
    MpcSolveResult r;
    solver->Solve(*interior, Eigen::VectorXd::Zero(3), budget, &r);
    EXPECT_TRUE(r.usable()) << algorithm << ": " << r.message;
    EXPECT_LE((r.z - Vec({0.3, -0.2, 0.5})).lpNorm<Eigen::Infinity>(), 1e-4) << algorithm << ": " << r.message;
    solver->Solve(*active, Eigen::VectorXd::Zero(3), budget, &r);
    EXPECT_TRUE(r.usable()) << algorithm << ": " << r.message;
    EXPECT_LE((r.z - Vec({1, 0, 0.2})).lpNorm<Eigen::Infinity>(), 1e-4) << algorithm << ": " << r.message;
  }
}

TEST(MpcSolverNlopt, DerivativeFreeAlgorithmIsRefusedWithTheAllowedList) {
  if (!test::BuildRegistry().Has(PluginCategory::kMpcSolver, "nlopt")) GTEST_SKIP() << "nlopt not built";
  for (const char* bad : {"LN_COBYLA", "GN_DIRECT", "LD_AUGLAG", "LD_SLSQPP"}) {
    try {
      MakeSolver("nlopt", {{"algorithm", bad}});
      FAIL() << bad << " was accepted";
    } catch (const InputError& e) {
      const std::string msg = e.what();
      EXPECT_NE(msg.find(std::string("unknown value '") + bad + "'"), std::string::npos) << msg;
      EXPECT_NE(msg.find("LD_SLSQP"), std::string::npos) << msg;
      EXPECT_NE(msg.find("LD_MMA"), std::string::npos) << msg;
    }
  }
}

TEST(MpcSolverCeres, ActiveSetNeedsItsRounds) {
  // Problem (b2) needs a second round (z₁ held at its upper bound, then z₂, z₃ solved): one round is
  // not enough and says so; the default settles at the derived optimum (1, 0, 0.2).
  if (!test::BuildRegistry().Has(PluginCategory::kMpcSolver, "ceres")) GTEST_SKIP() << "ceres not built";
  auto nlp = ConvexCoupledActive();
  MpcSolveResult r;
  MakeSolver("ceres", {{"max_active_set_rounds", "1"}})->Solve(*nlp, Eigen::VectorXd::Zero(3), Roomy(), &r);
  EXPECT_EQ(r.status, MpcSolveStatus::kIterationLimit) << r.message;
  EXPECT_NE(r.message.find("the active set still changed after max_active_set_rounds"), std::string::npos) << r.message;
  MakeSolver("ceres", {})->Solve(*nlp, Eigen::VectorXd::Zero(3), Roomy(), &r);
  EXPECT_EQ(r.status, MpcSolveStatus::kSolved) << r.message;
  EXPECT_LE((r.z - Vec({1, 0, 0.2})).lpNorm<Eigen::Infinity>(), kZTol) << r.message;
  EXPECT_NE(r.message.find("1 held at bounds"), std::string::npos) << r.message;
}

TEST(MpcSolverIpopt, UnknownHessianChoiceIsRefused) {
  if (!test::BuildRegistry().Has(PluginCategory::kMpcSolver, "ipopt")) GTEST_SKIP() << "ipopt not built";
  try {
    MakeSolver("ipopt", {{"hessian", "bfgs"}});
    FAIL() << "hessian = bfgs was accepted";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("exact, gauss_newton, lbfgs"), std::string::npos) << e.what();
  }
}

// ---- the seam, with a scripted solver -------------------------------------------------------------

class ScriptedSolver final : public MpcSolver {
 public:
  std::function<void(MpcNlp&, const MpcSolverBudget&, MpcSolveResult*)> script;
  int calls = 0;
  Eigen::VectorXd z_on_entry;

 private:
  void DoSolve(MpcNlp& nlp, const MpcSolverBudget& budget, MpcSolveResult* result) override {
    ++calls;
    z_on_entry = result->z;
    script(nlp, budget, result);
  }
};

void Succeed(MpcSolveResult* r, const Eigen::VectorXd& z) {
  r->z = z;
  r->status = MpcSolveStatus::kSolved;
  r->message = "scripted";
  r->iterations = 3;
}

TEST(MpcSolverSeam, ProjectsTheStartAndReEvaluatesTheObjective) {
  auto nlp = ConvexInterior();
  ScriptedSolver s;
  MpcSolveResult r;
  r.objective = 123;  // stale values from an earlier solve are overwritten
  r.cost_evaluations = 99;
  s.script = [](MpcNlp& nlp, const MpcSolverBudget&, MpcSolveResult* r) {
    Eigen::VectorXd res(5);
    nlp.Cost(r->z.data(), nullptr);  // two counted evaluations
    nlp.Residuals(r->z.data(), res.data(), nullptr);
    Succeed(r, Vec({0.3, -0.2, 0.5}));
  };
  s.Solve(*nlp, Vec({2, -3, 0.25}), MpcSolverBudget{}, &r);
  EXPECT_EQ(s.z_on_entry, Vec({1, -1, 0.25}));
  EXPECT_EQ(r.status, MpcSolveStatus::kSolved);
  EXPECT_EQ(r.cost_evaluations, 2);
  EXPECT_EQ(r.iterations, 3);
  EXPECT_NEAR(r.objective, 0.08, 1e-15);  // f(z*) = ‖e‖², problem (a)
  EXPECT_GE(r.solve_time_s, 0.0);
}

TEST(MpcSolverSeam, InvalidInputsNeverReachThePlugin) {
  auto nlp = ConvexInterior();
  ScriptedSolver s;
  s.script = [](MpcNlp&, const MpcSolverBudget&, MpcSolveResult* r) { Succeed(r, Eigen::VectorXd::Zero(3)); };
  MpcSolveResult r;
  struct Case {
    Eigen::VectorXd z0;
    MpcSolverBudget budget;
    std::string expected;
  };
  MpcSolverBudget zero_iterations, zero_time, nan_tolerance, inf_time;
  zero_iterations.max_iterations = 0;
  zero_time.max_time_s = 0;
  nan_tolerance.tolerance = kNaN;
  inf_time.max_time_s = std::numeric_limits<double>::infinity();
  const std::vector<Case> cases = {
      {Eigen::VectorXd::Zero(4), {}, "the start z0 has 4 entries; the NLP has 3 variables"},
      {Vec({0, std::numeric_limits<double>::infinity(), 0}), {}, "entry 1 is inf"},
      {Eigen::VectorXd::Zero(3), zero_iterations, "max_iterations must be an integer >= 1, got 0"},
      {Eigen::VectorXd::Zero(3), zero_time, "max_time_s must be a finite number > 0"},
      {Eigen::VectorXd::Zero(3), inf_time, "max_time_s must be a finite number > 0"},
      {Eigen::VectorXd::Zero(3), nan_tolerance, "tolerance must be a finite number > 0, got nan"},
  };
  for (const Case& c : cases) {
    s.Solve(*nlp, c.z0, c.budget, &r);
    EXPECT_EQ(r.status, MpcSolveStatus::kInvalidInput) << c.expected;
    EXPECT_NE(r.message.find(c.expected), std::string::npos) << r.message;
  }
  // Bad bounds of the NLP itself.
  nlp->set_bounds(Vec({-1, 1, -1}), Vec({1, 0, 1}));
  s.Solve(*nlp, Eigen::VectorXd::Zero(3), MpcSolverBudget{}, &r);
  EXPECT_EQ(r.status, MpcSolveStatus::kInvalidInput);
  EXPECT_NE(r.message.find("bound 1 is empty: lower 1 > upper 0"), std::string::npos) << r.message;
  nlp->set_bounds(Vec({-1, -1, -kNaN}), Vec({1, 1, 1}));
  s.Solve(*nlp, Eigen::VectorXd::Zero(3), MpcSolverBudget{}, &r);
  EXPECT_EQ(r.status, MpcSolveStatus::kInvalidInput);
  EXPECT_NE(r.message.find("bound 2 is not finite"), std::string::npos) << r.message;
  nlp->set_bounds(Eigen::VectorXd::Constant(2, -1), Eigen::VectorXd::Constant(3, 1));
  s.Solve(*nlp, Eigen::VectorXd::Zero(3), MpcSolverBudget{}, &r);
  EXPECT_EQ(r.status, MpcSolveStatus::kInvalidInput);
  EXPECT_NE(r.message.find("2 (lower) and 3 (upper) entries"), std::string::npos) << r.message;

  EXPECT_EQ(s.calls, 0);
  EXPECT_EQ(nlp->calls, 0);
  EXPECT_THROW(s.Solve(*nlp, Eigen::VectorXd::Zero(3), MpcSolverBudget{}, nullptr), std::invalid_argument);
}

TEST(MpcSolverSeam, ChecksTheFinalPoint) {
  auto nlp = ConvexInterior();
  ScriptedSolver s;
  MpcSolveResult r;
  // A violation within 1e-9·(1 + |bound|) is rounding: projected silently, status kept.
  s.script = [](MpcNlp&, const MpcSolverBudget&, MpcSolveResult* r) { Succeed(r, Vec({1 + 1.5e-9, 0, -1 - 1e-9})); };
  s.Solve(*nlp, Eigen::VectorXd::Zero(3), MpcSolverBudget{}, &r);
  EXPECT_EQ(r.status, MpcSolveStatus::kSolved) << r.message;
  EXPECT_EQ(r.z, Vec({1, 0, -1}));
  // A real violation is a numerical failure, and z falls back to the projected start.
  s.script = [](MpcNlp&, const MpcSolverBudget&, MpcSolveResult* r) { Succeed(r, Vec({1.01, 0, 0})); };
  s.Solve(*nlp, Vec({0.5, 2, 0}), MpcSolverBudget{}, &r);
  EXPECT_EQ(r.status, MpcSolveStatus::kNumericalFailure);
  EXPECT_NE(r.message.find("violates upper bound 0: 1.01 > 1"), std::string::npos) << r.message;
  EXPECT_NE(r.message.find("(solver: scripted)"), std::string::npos) << r.message;
  EXPECT_EQ(r.z, Vec({0.5, 1, 0}));
  // Non-finite, wrong size.
  s.script = [](MpcNlp&, const MpcSolverBudget&, MpcSolveResult* r) { Succeed(r, Vec({0, kNaN, 0})); };
  s.Solve(*nlp, Eigen::VectorXd::Zero(3), MpcSolverBudget{}, &r);
  EXPECT_EQ(r.status, MpcSolveStatus::kNumericalFailure);
  EXPECT_NE(r.message.find("not finite (entry 1 = nan)"), std::string::npos) << r.message;
  EXPECT_TRUE(r.z.allFinite());
  s.script = [](MpcNlp&, const MpcSolverBudget&, MpcSolveResult* r) { Succeed(r, Eigen::VectorXd::Zero(2)); };
  s.Solve(*nlp, Eigen::VectorXd::Zero(3), MpcSolverBudget{}, &r);
  EXPECT_EQ(r.status, MpcSolveStatus::kNumericalFailure);
  EXPECT_NE(r.message.find("2 entries, expected 3"), std::string::npos) << r.message;
  EXPECT_EQ(r.z.size(), 3);
}

TEST(MpcSolverSeam, ExceptionsBecomeFailedStatus) {
  auto nlp = ConvexInterior();
  ScriptedSolver s;
  MpcSolveResult r;
  s.script = [](MpcNlp&, const MpcSolverBudget&, MpcSolveResult*) { throw std::runtime_error("back end exploded"); };
  ASSERT_NO_THROW(s.Solve(*nlp, Eigen::VectorXd::Zero(3), MpcSolverBudget{}, &r));
  EXPECT_EQ(r.status, MpcSolveStatus::kFailed);
  EXPECT_EQ(r.message, "the solver threw: back end exploded");
  EXPECT_EQ(r.z, Eigen::VectorXd::Zero(3));
  s.script = [](MpcNlp&, const MpcSolverBudget&, MpcSolveResult*) { throw 42; };
  ASSERT_NO_THROW(s.Solve(*nlp, Eigen::VectorXd::Zero(3), MpcSolverBudget{}, &r));
  EXPECT_EQ(r.status, MpcSolveStatus::kFailed);
}

TEST(MpcSolverSeam, DoesNotAllocateAfterTheFirstSolve) {
  // The seam itself (validation, projection, counting, timing, checks, objective) and the
  // Gauss–Newton Hessian reuse their storage: a second solve of the same size allocates nothing.
  // (The NLP is the linear MPC (d), whose own evaluations do not allocate.)
  auto nlp = LinearMpcSaturated();
  ScriptedSolver s;
  s.script = [](MpcNlp& nlp, const MpcSolverBudget&, MpcSolveResult* r) {
    double H[100];
    nlp.GaussNewtonHessian(r->z.data(), H);
    r->z[0] = 1;
    r->status = MpcSolveStatus::kSolved;
    r->message = "ok";
  };
  const Eigen::VectorXd z0 = Eigen::VectorXd::Constant(LinearMpc::kN, 3);
  MpcSolveResult r;
  s.Solve(*nlp, z0, MpcSolverBudget{}, &r);
  const MpcSolverBudget budget;
  const long allocations = CountAllocations([&] { s.Solve(*nlp, z0, budget, &r); });
  if (allocations < 0) GTEST_SKIP() << "no allocation counter in this build";
  EXPECT_EQ(allocations, 0);
  // The counter sees allocations at all (a resized result vector is one).
  MpcSolveResult fresh;
  EXPECT_GE(CountAllocations([&] { s.Solve(*nlp, z0, budget, &fresh); }), 1);
  EXPECT_EQ(r.status, MpcSolveStatus::kSolved) << r.message;
}

TEST(MpcSolverProjectedNewton, DoesNotAllocateAfterTheFirstSolve) {
  // projected_newton sizes its work arrays on the first solve of a size; a later solve of the
  // same size (here the LSTM MPC of the fixture, a set-point step 6 -> 8 pH with active bounds, with
  // either Hessian, and the saturated linear MPC with Gauss-Newton) allocates nothing.
  if (!test::BuildRegistry().Has(PluginCategory::kMpcSolver, "projected_newton")) GTEST_SKIP() << "not built";
  for (const char* hessian : {"gauss_newton", "exact"}) {
    SCOPED_TRACE(hessian);
    auto solver = MakeSolver("projected_newton", {{"hessian", hessian}});
    std::unique_ptr<MpcNlp> lstm(FixtureProblem(6.0, 8.0));
    std::unique_ptr<MpcNlp> linear(LinearMpcSaturated());
    const Eigen::VectorXd z_lstm = FixtureReference(6.0, 8.0).u_bar_plan, z_linear = Eigen::VectorXd::Zero(10);
    const MpcSolverBudget budget;
    MpcSolveResult r;
    solver->Solve(*lstm, z_lstm, budget, &r);
    ASSERT_TRUE(r.usable()) << r.message;
    const long allocations = CountAllocations([&] { solver->Solve(*lstm, z_lstm, budget, &r); });
    if (allocations < 0) GTEST_SKIP() << "no allocation counter in this build";
    EXPECT_EQ(allocations, 0);
    EXPECT_TRUE(r.usable()) << r.message;
    EXPECT_GE(r.iterations, 1);
    if (std::string(hessian) == "exact") continue;  // the linear test NLP's own Hessian allocates (a GEMM temporary)
    solver->Solve(*linear, z_linear, budget, &r);
    EXPECT_EQ(CountAllocations([&] { solver->Solve(*linear, z_linear, budget, &r); }), 0);
    EXPECT_TRUE(r.usable()) << r.message;
  }
}

TEST(MpcSolverSeam, StatusNames) {
  EXPECT_STREQ(ToString(MpcSolveStatus::kSolved), "solved");
  EXPECT_STREQ(ToString(MpcSolveStatus::kAcceptable), "acceptable");
  EXPECT_STREQ(ToString(MpcSolveStatus::kIterationLimit), "iteration_limit");
  EXPECT_STREQ(ToString(MpcSolveStatus::kTimeLimit), "time_limit");
  EXPECT_STREQ(ToString(MpcSolveStatus::kNumericalFailure), "numerical_failure");
  EXPECT_STREQ(ToString(MpcSolveStatus::kInvalidInput), "invalid_input");
  EXPECT_STREQ(ToString(MpcSolveStatus::kFailed), "failed");
  EXPECT_EQ(MpcSolverBudget{}.Validate(), "");
}

TEST(MpcNlpGaussNewton, IsTwoJtJ) {
  // Rosenbrock at z = (0.3, −0.7): J = [−20z₁ 10; −1 0] = [−6 10; −1 0], so
  // 2JᵀJ = 2 [36 + 1, −60; −60, 100] = [74 −120; −120 200].
  auto nlp = RosenbrockInterior();
  const double z[2] = {0.3, -0.7};
  double H[4];
  nlp->GaussNewtonHessian(z, H);
  EXPECT_NEAR(H[0], 74, 1e-12);
  EXPECT_NEAR(H[1], -120, 1e-12);
  EXPECT_NEAR(H[2], -120, 1e-12);
  EXPECT_NEAR(H[3], 200, 1e-12);
  // At a zero-residual point (1, 1) Gauss–Newton equals the exact Hessian.
  const double z1[2] = {1, 1};
  double Hx[4];
  nlp->GaussNewtonHessian(z1, H);
  nlp->Hessian(z1, Hx);
  for (int k = 0; k < 4; ++k) EXPECT_NEAR(H[k], Hx[k], 1e-12);
  // A larger problem after a smaller one (the work buffer grows).
  auto mpc = LinearMpcInterior();
  Eigen::VectorXd u = Eigen::VectorXd::Constant(LinearMpc::kN, 0.1);
  RowMajor H10(LinearMpc::kN, LinearMpc::kN), J(2 * LinearMpc::kN, LinearMpc::kN);
  Eigen::VectorXd res(2 * LinearMpc::kN);
  mpc->GaussNewtonHessian(u.data(), H10.data());
  mpc->Residuals(u.data(), res.data(), J.data());
  EXPECT_LE((H10 - 2.0 * J.transpose() * J).lpNorm<Eigen::Infinity>(), 1e-12);
}

}  // namespace
}  // namespace issmpc
