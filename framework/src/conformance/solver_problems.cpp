// The mpc_solver conformance problems with known optima (solver_problems.h), each derived by hand.
#include "solver_problems.h"

#include <Eigen/QR>
#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

namespace issmpc::conformance {
namespace {
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
}  // namespace

Eigen::VectorXd Vec(std::initializer_list<double> v) {
  Eigen::VectorXd out(static_cast<Eigen::Index>(v.size()));
  std::copy(v.begin(), v.end(), out.data());
  return out;
}

SumOfSquaresNlp::SumOfSquaresNlp(int n, int m, Eigen::VectorXd lower, Eigen::VectorXd upper)
    : n_(n), m_(m), lower_(std::move(lower)), upper_(std::move(upper)), r_(m), J_(m, n) {}

double SumOfSquaresNlp::Cost(const double* z, double* gradient) {
  ++calls;
  Eval(z, r_.data(), gradient != nullptr ? J_.data() : nullptr);
  if (gradient != nullptr) Eigen::Map<Eigen::VectorXd>(gradient, n_).noalias() = 2.0 * J_.transpose() * r_;
  return r_.squaredNorm() + constant_cost();
}

void SumOfSquaresNlp::Residuals(const double* z, double* residuals, double* jacobian_row_major) {
  ++calls;
  Eval(z, residuals, jacobian_row_major);
}

void SumOfSquaresNlp::set_bounds(Eigen::VectorXd lower, Eigen::VectorXd upper) {
  lower_ = std::move(lower);
  upper_ = std::move(upper);
}

// ---- (a), (b): linear least squares ----------------------------------------------------------------

/// r(z) = M (z − z_u) + e with Mᵀe = 0 and M of full column rank. Then
///   f(z) = (z − z_u)ᵀ MᵀM (z − z_u) + 2 eᵀM (z − z_u) + ‖e‖² = (z − z_u)ᵀ MᵀM (z − z_u) + ‖e‖²,
/// a strictly convex quadratic whose unconstrained minimiser is z_u with f = ‖e‖², and whose
/// bound-constrained minimiser is the unique KKT point (derived per case below). ∇²f = 2 MᵀM.
LinearLsq::LinearLsq(RowMajor M, Eigen::VectorXd z_u, Eigen::VectorXd e, Eigen::VectorXd lower, Eigen::VectorXd upper)
    : SumOfSquaresNlp(static_cast<int>(M.cols()), static_cast<int>(M.rows()), std::move(lower), std::move(upper)),
      M_(std::move(M)),
      z_u_(std::move(z_u)),
      e_(std::move(e)) {}

void LinearLsq::Hessian(const double*, double* H) {
  Eigen::Map<RowMajor>(H, M_.cols(), M_.cols()) = 2.0 * M_.transpose() * M_;
}

void LinearLsq::Eval(const double* z, double* r, double* J) const {
  Eigen::Map<Eigen::VectorXd>(r, M_.rows()) = M_ * (Eigen::Map<const Eigen::VectorXd>(z, M_.cols()) - z_u_) + e_;
  if (J != nullptr) Eigen::Map<RowMajor>(J, M_.rows(), M_.cols()) = M_;
}

namespace {
/// M (5×3) with rows e₁, e₂, e₃, e₁+e₂, e₂+e₃:  MᵀM = [2 1 0; 1 3 1; 0 1 2] (positive definite).
/// e = 0.1·(−1, −2, −1, 1, 1): Mᵀe = 0.1·(−1+1, −2+1+1, −1+1) = 0, ‖e‖² = 0.08.
RowMajor CoupledM() {
  RowMajor M(5, 3);
  M << 1, 0, 0, 0, 1, 0, 0, 0, 1, 1, 1, 0, 0, 1, 1;
  return M;
}
Eigen::VectorXd CoupledE() { return 0.1 * Vec({-1, -2, -1, 1, 1}); }
}  // namespace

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

// ---- (c): Rosenbrock -----------------------------------------------------------------------------

/// r = [10(z₂ − z₁²), 1 − z₁],  J = [−20z₁ 10; −1 0],  ∇²f = [1200z₁² − 400z₂ + 2, −400z₁; −400z₁, 200].
Rosenbrock::Rosenbrock(Eigen::VectorXd lower, Eigen::VectorXd upper)
    : SumOfSquaresNlp(2, 2, std::move(lower), std::move(upper)) {}

void Rosenbrock::Hessian(const double* z, double* H) {
  H[0] = 1200 * z[0] * z[0] - 400 * z[1] + 2;
  H[1] = H[2] = -400 * z[0];
  H[3] = 200;
}

void Rosenbrock::Eval(const double* z, double* r, double* J) const {
  r[0] = 10 * (z[1] - z[0] * z[0]);
  r[1] = 1 - z[0];
  if (J != nullptr) {
    J[0] = -20 * z[0];
    J[1] = 10;
    J[2] = -1;
    J[3] = 0;
  }
}

/// (c1) box [−2, 2]² contains the unconstrained minimiser (1, 1) with f = 0 (both residuals zero).
std::unique_ptr<Rosenbrock> RosenbrockInterior() {
  return std::make_unique<Rosenbrock>(Eigen::VectorXd::Constant(2, -2), Eigen::VectorXd::Constant(2, 2));
}
/// (c2) z₁ ≤ 0.5: f ≥ (1 − z₁)² ≥ 0.25, with equality only at z₁ = 0.5, z₂ = z₁² = 0.25 (inside
/// [−2, 2]): z* = (0.5, 0.25), f* = 0.25, upper bound of z₁ active (∂f/∂z₁ = −2(1 − 0.5) = −1 < 0).
std::unique_ptr<Rosenbrock> RosenbrockActive() { return std::make_unique<Rosenbrock>(Vec({-2, -2}), Vec({0.5, 2})); }

// ---- (d): shaped like the MPC ----------------------------------------------------------------------

/// N = 10, single shooting over U, box on u: a scalar stable linear model x(k+1) = a x(k) + b u(k)
/// with equilibrium x̄ = b ū / (1 − a), cost (as eq. mpc:costfunction)
///   f = Σ_{i=0}^{N−1} [ (x(i) − x̄)² + R (u(i) − ū)² ] + p (x(N) − x̄)²,
/// residuals √R (u(i) − ū), i = 0..N−1; (x(i) − x̄), i = 1..N−1; √p (x(N) − x̄); the i = 0 state term
/// is constant_cost(). ∂x(i)/∂u(j) = a^{i−1−j} b for j < i. Linear residuals: ∇²f = 2JᵀJ exactly.
LinearMpc::LinearMpc(double u_bar, double x0)
    : SumOfSquaresNlp(kN, 2 * kN, Eigen::VectorXd::Constant(kN, -1), Eigen::VectorXd::Constant(kN, 1)),
      u_bar_(u_bar),
      x_bar_(kB * u_bar / (1 - kA)),
      x0_(x0) {}

void LinearMpc::Hessian(const double* z, double* H) {  // exact 2JᵀJ: r is affine (J does not depend on z)
  Eval(z, r_.data(), J_.data());
  Eigen::Map<RowMajor>(H, kN, kN).noalias() = 2.0 * J_.transpose() * J_;
}

void LinearMpc::Eval(const double* z, double* r, double* J) const {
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

/// (d1) ū = 0.25 (x̄ = 0.5), x(0) = 0: the unconstrained minimiser of this convex quadratic solves the
/// linear least-squares problem min ‖J U + r(0)‖², computed exactly by QR (AffineLeastSquaresMinimiser);
/// the check makes sure it lies strictly inside the box, so it is the constrained optimum too.
std::unique_ptr<LinearMpc> LinearMpcInterior() { return std::make_unique<LinearMpc>(0.25, 0.0); }
/// (d2) saturation: ū = 1.5 > u_max = 1 (x̄ = 3), x(0) = 0. For any U in the box,
/// x(i) ≤ b(1 − aⁱ)/(1 − a) < x̄ and u(i) − ū < 0, so every term of
///   ∂f/∂u(j) = 2R(u(j) − ū) + Σ_{i>j} 2 w_i (x(i) − x̄) a^{i−1−j} b
/// is negative: f decreases in every u(j) on the whole box, and the minimiser is U* = u_max = 1
/// (all ten upper bounds active).
std::unique_ptr<LinearMpc> LinearMpcSaturated() { return std::make_unique<LinearMpc>(1.5, 0.0); }

Eigen::VectorXd AffineLeastSquaresMinimiser(SumOfSquaresNlp& nlp) {
  const int n = nlp.num_variables(), m = nlp.num_residuals();
  const Eigen::VectorXd zero = Eigen::VectorXd::Zero(n);
  Eigen::VectorXd r0(m);
  RowMajor J(m, n);
  nlp.Residuals(zero.data(), r0.data(), J.data());
  return Eigen::MatrixXd(J).colPivHouseholderQr().solve(-r0);
}

// ---- failing NLPs ----------------------------------------------------------------------------------

ThrowingNlp::ThrowingNlp(int good_calls)
    : SumOfSquaresNlp(3, 5, Eigen::VectorXd::Constant(3, -1), Eigen::VectorXd::Constant(3, 1)),
      inner_(ConvexInterior()),
      good_calls_(good_calls) {}

void ThrowingNlp::Hessian(const double* z, double* H) { inner_->Hessian(z, H); }

void ThrowingNlp::Eval(const double* z, double* r, double* J) const {
  if (calls > good_calls_) throw std::runtime_error("model evaluation failed on purpose");
  inner_->Residuals(z, r, J);
}

// ---- (f): a general inequality constraint ------------------------------------------------------------

double ConstrainedLsq::Cost(const double* z, double* gradient) {
  ++calls;
  return inner_->Cost(z, gradient);
}

void ConstrainedLsq::Residuals(const double* z, double* r, double* J) {
  ++calls;
  inner_->Residuals(z, r, J);
}

void ConstrainedLsq::Constraints(const double* z, double* c, double* jacobian_row_major) {
  c[0] = a_.dot(Eigen::Map<const Eigen::VectorXd>(z, a_.size())) - b_;
  if (jacobian_row_major != nullptr) std::copy(a_.data(), a_.data() + a_.size(), jacobian_row_major);
}

/// (f) the separable problem of (b1) (MᵀM = 2I, ‖e‖² = 0.02: f = 2‖z − z_u‖² + 0.02) with
/// z_u = (0.5, 0.5, 0) inside the box [−1, 1]³ and the constraint z₁ + z₂ ≤ 0.4, which z_u violates.
/// f is a multiple of the distance to z_u, so z* is z_u projected onto the half-space:
/// z* = z_u − ((aᵀz_u − b)/‖a‖²) a = (0.5, 0.5, 0) − 0.3·(1, 1, 0) = (0.2, 0.2, 0), inside the box;
/// f* = 2(0.3² + 0.3²) + 0.02 = 0.38. KKT: ∇f = 4(z* − z_u) = (−1.2, −1.2, 0) = −λa with λ = 1.2 > 0.
std::unique_ptr<ConstrainedLsq> ConvexLinearConstraint() {
  RowMajor M(4, 3);
  M << 1, 1, 0, 1, -1, 0, 0, 0, 1, 0, 0, 1;
  auto inner = std::make_unique<LinearLsq>(M, Vec({0.5, 0.5, 0}), 0.1 * Vec({0, 0, 1, -1}),
                                           Eigen::VectorXd::Constant(3, -1), Eigen::VectorXd::Constant(3, 1));
  return std::make_unique<ConstrainedLsq>(std::move(inner), Vec({1, 1, 0}), 0.4);
}

NanNlp::NanNlp() : SumOfSquaresNlp(3, 5, Eigen::VectorXd::Constant(3, -1), Eigen::VectorXd::Constant(3, 1)) {}

void NanNlp::Hessian(const double*, double* H) { std::fill_n(H, 9, kNaN); }

void NanNlp::Eval(const double*, double* r, double* J) const {
  std::fill_n(r, 5, kNaN);
  if (J != nullptr) std::fill_n(J, 15, kNaN);
}

double ForwardingNlp::Cost(const double* z, double* gradient) {
  ++calls;
  return inner_.Cost(z, gradient);
}

void ForwardingNlp::Residuals(const double* z, double* r, double* J) {
  ++calls;
  inner_.Residuals(z, r, J);
}

void ForwardingNlp::Hessian(const double* z, double* H) {
  if (gauss_newton_only_) {
    throw std::logic_error("this NLP is Gauss-Newton only (has_exact_hessian() is false): Hessian must not be called");
  }
  inner_.Hessian(z, H);
}

double KktResidual(MpcNlp& nlp, const Eigen::VectorXd& z) {
  Eigen::VectorXd g(z.size());
  nlp.Cost(z.data(), g.data());
  return ((z - g).cwiseMax(nlp.lower()).cwiseMin(nlp.upper()) - z).lpNorm<Eigen::Infinity>();
}

MpcSolverBudget Roomy() {
  MpcSolverBudget b;
  b.max_iterations = 500;
  b.max_time_s = 10.0;
  b.tolerance = 1e-10;
  return b;
}

double Median(std::vector<double> v) {
  if (v.empty()) return kNaN;
  std::sort(v.begin(), v.end());
  const std::size_t h = v.size() / 2;
  return v.size() % 2 ? v[h] : 0.5 * (v[h - 1] + v[h]);
}

}  // namespace issmpc::conformance
