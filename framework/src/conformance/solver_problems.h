#pragma once
// The test problems of the mpc_solver conformance checks (conformance_mpc_solver.cpp), after Drake's
// optimization_examples: bound-constrained NLPs with KNOWN optima, derived by hand in
// solver_problems.cpp, and the paper's MPC on the certified fixture LSTM (fixture.h) with a tight,
// KKT-checked reference. Internal to the conformance layer; tests/mpc_solver_conformance_test.cpp
// includes it for its seam tests and measurements, which solve the same problems.
#include <Eigen/Core>
#include <initializer_list>
#include <memory>
#include <string>
#include <vector>

#include "issmpc/mpc.h"

namespace issmpc::conformance {

using RowMajor = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

Eigen::VectorXd Vec(std::initializer_list<double> v);

/// An NLP that counts the Cost/Residuals calls made on it, so the seam's count can be checked.
class CountedNlp : public MpcNlp {
 public:
  int calls = 0;  ///< Cost + Residuals calls
};

/// f(z) = ‖r(z)‖² + constant_cost() with ∇f = 2 Jᵀ r, from a subclass's Eval(z, r, J).
class SumOfSquaresNlp : public CountedNlp {
 public:
  SumOfSquaresNlp(int n, int m, Eigen::VectorXd lower, Eigen::VectorXd upper);
  int num_variables() const override { return n_; }
  int num_residuals() const override { return m_; }
  const Eigen::VectorXd& lower() const override { return lower_; }
  const Eigen::VectorXd& upper() const override { return upper_; }
  double Cost(const double* z, double* gradient) override;
  void Residuals(const double* z, double* residuals, double* jacobian_row_major) override;
  void set_bounds(Eigen::VectorXd lower, Eigen::VectorXd upper);

 protected:
  /// r(z) and, if J is not null, ∂r/∂z row-major.
  virtual void Eval(const double* z, double* r, double* J) const = 0;

 private:
  int n_, m_;
  Eigen::VectorXd lower_, upper_;
  Eigen::VectorXd r_;
  RowMajor J_;
};

/// Linear least squares r(z) = M (z − z_u) + e with Mᵀe = 0 and M of full column rank: a strictly
/// convex quadratic (solver_problems.cpp derives its minimisers). ∇²f = 2 MᵀM.
class LinearLsq final : public SumOfSquaresNlp {
 public:
  LinearLsq(RowMajor M, Eigen::VectorXd z_u, Eigen::VectorXd e, Eigen::VectorXd lower, Eigen::VectorXd upper);
  void Hessian(const double* z, double* H) override;

 private:
  void Eval(const double* z, double* r, double* J) const override;
  RowMajor M_;
  Eigen::VectorXd z_u_, e_;
};

/// Rosenbrock in residual form r = [10(z₂ − z₁²), 1 − z₁]: f = 100(z₂ − z₁²)² + (1 − z₁)² ≥ 0.
class Rosenbrock final : public SumOfSquaresNlp {
 public:
  Rosenbrock(Eigen::VectorXd lower, Eigen::VectorXd upper);
  void Hessian(const double* z, double* H) override;

 private:
  void Eval(const double* z, double* r, double* J) const override;
};

/// Shaped like the MPC (N = 10, single shooting over U, box on u): a scalar stable linear model
/// x(k+1) = a x(k) + b u(k) with the cost of eq. (mpc:costfunction) (solver_problems.cpp). Its
/// evaluations, exact Hessian included, allocate nothing.
class LinearMpc final : public SumOfSquaresNlp {
 public:
  static constexpr int kN = 10;
  static constexpr double kA = 0.9, kB = 0.2, kR = 5.0, kP = 10.0;
  LinearMpc(double u_bar, double x0);
  double constant_cost() const override { return (x0_ - x_bar_) * (x0_ - x_bar_); }
  void Hessian(const double* z, double* H) override;
  double x_bar() const { return x_bar_; }
  double x0() const { return x0_; }
  /// The receding-horizon move: x(0) ← a x(0) + b u(0) (the plant follows the model exactly).
  void Advance(double u0) { x0_ = kA * x0_ + kB * u0; }

 private:
  void Eval(const double* z, double* r, double* J) const override;
  double u_bar_, x_bar_, x0_;
  Eigen::VectorXd r_ = Eigen::VectorXd(2 * kN);
  RowMajor J_ = RowMajor(2 * kN, kN);
};

/// A LinearLsq with one general inequality constraint aᵀz ≤ b (MpcNlp::Constraints), for the solvers
/// that take constraints (MpcSolver::CheckConstraintSupport).
class ConstrainedLsq final : public CountedNlp {
 public:
  ConstrainedLsq(std::unique_ptr<LinearLsq> inner, Eigen::VectorXd a, double b)
      : inner_(std::move(inner)), a_(std::move(a)), b_(b) {}
  int num_variables() const override { return inner_->num_variables(); }
  int num_residuals() const override { return inner_->num_residuals(); }
  const Eigen::VectorXd& lower() const override { return inner_->lower(); }
  const Eigen::VectorXd& upper() const override { return inner_->upper(); }
  double constant_cost() const override { return inner_->constant_cost(); }
  double Cost(const double* z, double* gradient) override;
  void Residuals(const double* z, double* r, double* J) override;
  void Hessian(const double* z, double* H) override { inner_->Hessian(z, H); }
  int num_constraints() const override { return 1; }
  void Constraints(const double* z, double* c, double* jacobian_row_major) override;

 private:
  std::unique_ptr<LinearLsq> inner_;
  Eigen::VectorXd a_;
  double b_;
};

/// Throws from Cost/Residuals after `good_calls` evaluations (an NLP bug or an InputError deep down).
class ThrowingNlp final : public SumOfSquaresNlp {
 public:
  explicit ThrowingNlp(int good_calls);
  void Hessian(const double* z, double* H) override;

 private:
  void Eval(const double* z, double* r, double* J) const override;
  std::unique_ptr<LinearLsq> inner_;
  int good_calls_;
};

/// f = NaN everywhere: no solver may report that as usable, or crash.
class NanNlp final : public SumOfSquaresNlp {
 public:
  NanNlp();
  void Hessian(const double* z, double* H) override;

 private:
  void Eval(const double* z, double* r, double* J) const override;
};

/// Counts the calls made on another NLP (here: the fixture's MpcProblem).
class ForwardingNlp final : public CountedNlp {
 public:
  /// gauss_newton_only: declares has_exact_hessian() false and throws on Hessian (a model class
  /// without a second-order kernel), whatever `inner` offers.
  explicit ForwardingNlp(MpcNlp& inner, bool gauss_newton_only = false)
      : inner_(inner), gauss_newton_only_(gauss_newton_only) {}
  int num_variables() const override { return inner_.num_variables(); }
  int num_residuals() const override { return inner_.num_residuals(); }
  const Eigen::VectorXd& lower() const override { return inner_.lower(); }
  const Eigen::VectorXd& upper() const override { return inner_.upper(); }
  double constant_cost() const override { return inner_.constant_cost(); }
  double Cost(const double* z, double* gradient) override;
  void Residuals(const double* z, double* r, double* J) override;
  void Hessian(const double* z, double* H) override;
  bool has_exact_hessian() const override { return !gauss_newton_only_ && inner_.has_exact_hessian(); }
  // GaussNewtonHessian: the base's 2JᵀJ through Residuals (counted), as MpcProblem has none.

 private:
  MpcNlp& inner_;
  bool gauss_newton_only_;
};

// The problems (known optima derived in solver_problems.cpp).
std::unique_ptr<LinearLsq> ConvexInterior();               ///< (a)  z* = (0.3, −0.2, 0.5), f* = 0.08
std::unique_ptr<LinearLsq> ConvexSeparableActive();        ///< (b1) z* = (1, −0.4, −1), f* = 2.52
std::unique_ptr<LinearLsq> ConvexCoupledActive();          ///< (b2) z* = (1, 0, 0.2), f* = 0.48
std::unique_ptr<LinearLsq> ConvexFixedVariable();          ///< (b3) z* = (0.2, 0, 0), f* = 0.48
std::unique_ptr<Rosenbrock> RosenbrockInterior();          ///< (c1) z* = (1, 1), f* = 0
std::unique_ptr<Rosenbrock> RosenbrockActive();            ///< (c2) z* = (0.5, 0.25), f* = 0.25
std::unique_ptr<LinearMpc> LinearMpcInterior();            ///< (d1) z* = AffineLeastSquaresMinimiser
std::unique_ptr<LinearMpc> LinearMpcSaturated();           ///< (d2) z* = u_max = 1
std::unique_ptr<ConstrainedLsq> ConvexLinearConstraint();  ///< (f) z₁ + z₂ ≤ 0.4 active: z* = (0.2, 0.2, 0), f* = 0.38

/// The exact minimiser of a problem with affine residuals: z = argmin ‖r(0) + J z‖² (QR).
Eigen::VectorXd AffineLeastSquaresMinimiser(SumOfSquaresNlp& nlp);

/// ‖Π(z − ∇f(z)) − z‖∞: zero exactly at a KKT point of the box-constrained problem.
double KktResidual(MpcNlp& nlp, const Eigen::VectorXd& z);

/// A budget with room: the accuracy checks must not be limited by it.
MpcSolverBudget Roomy();

/// pH → the fixture's normalised output.
double NormalizedPh(double ph);

/// (e) the MPC itself: MpcProblem on the certified fixture model with the paper's tuning, steering
/// from the equilibrium of pH `from_ph` to that of `to_ph`.
std::unique_ptr<MpcProblem> FixtureProblem(double from_ph, double to_ph);

/// The fixture MPC's reference optimum: a tight solve by the conformance layer's own projected
/// Newton method (solver_reference.cpp) from the equilibrium input plan ū, with its KKT residual.
struct MpcReference {
  Eigen::VectorXd z, u_bar_plan;
  double f = 0, kkt = 0;
  std::string by;  ///< how it was found (for messages)
};
/// Computed once per (from_ph, to_ph) (thread-safe).
const MpcReference& FixtureReference(double from_ph, double to_ph);

/// A tight bound-constrained minimisation from z0 (projected Newton with the exact Hessian, stopped
/// when no step lowers f any more): the reference of FixtureReference.
Eigen::VectorXd ReferenceMinimiser(MpcNlp& nlp, const Eigen::VectorXd& z0, int* iterations);

/// Closed loop on the fixture (the paper's set-point sequence 8, 6.5, 6, 7.5 pH after the start at
/// 7, `steps` samples each, the LSTM itself as the plant), warm-started by MpcController.
struct ClosedLoopStats {
  int solves = 0, iterations = 0, fallbacks = 0;
  std::vector<double> solve_times_s, iterations_per_solve;
  double sum_objective = 0;
  std::string first_failure;
};
ClosedLoopStats ClosedLoop(MpcSolver& solver, const MpcSolverBudget& budget, int steps);

double Median(std::vector<double> v);

}  // namespace issmpc::conformance
