// EquilibriumTracker (equilibrium_tracker.h): the offset-free MPC's moving target.
#include "equilibrium_tracker.h"

#include <cmath>
#include <limits>

#include "issmpc/text.h"

namespace issmpc::internal {
namespace {
constexpr double kSteadyTolerance = 1e-12;  // ‖f(χ, u) − χ‖∞, as FindEquilibrium's steady states
constexpr double kOutputTolerance = 1e-10;  // ‖ȳ(ū) − y_bar‖∞ of a target that was reached
constexpr int kMaxNewtonSteps = 20;
constexpr double kRefreshDistance = 1e-3;  // ‖ū − ū at the last Jacobian‖∞ (normalised) that takes new derivatives
}  // namespace

EquilibriumTracker::EquilibriumTracker(const RecurrentModel& model) : model_(model) {
  const int d = model.state_dim(), nu = model.nu(), ny = model.ny();
  model.OutputMap(&c_chi_, &b_y_);
  A_.resize(d, d);
  B_.resize(d, nu);
  I_minus_A_.resize(d, d);
  dchi_du_.resize(d, nu);
  dy_du_.resize(ny, nu);
  for (Eigen::VectorXd* v : {&next_, &r_, &delta_, &chi_cur_, &chi_trial_}) v->resize(d);
  for (Eigen::VectorXd* v : {&y_, &y_res_, &y_trial_, &y_target_}) v->resize(ny);
  for (Eigen::VectorXd* v : {&step_, &step_trial_, &u_jacobian_, &u_cur_, &u_trial_}) v->resize(nu);
  lu_chord_ = Eigen::PartialPivLU<Eigen::MatrixXd>(d);
  lu_newton_ = Eigen::PartialPivLU<Eigen::MatrixXd>(d);
  lu_input_ = Eigen::PartialPivLU<Eigen::MatrixXd>(nu);
}

// Newton on f(χ, u) − χ = 0 from a warm start; a step that does not reduce the residual is replaced
// by a contraction step χ ← f(χ, u), which converges for a δISS model from anywhere (Thm 2).
bool EquilibriumTracker::SteadyFrom(const Eigen::VectorXd& u, Eigen::VectorXd* chi) {
  for (int it = 0; it < 2000; ++it) {
    model_.StepJacobians(*chi, u, next_, A_, B_);
    r_ = next_ - *chi;
    const double res = r_.lpNorm<Eigen::Infinity>();
    if (!std::isfinite(res)) return false;
    if (res <= kSteadyTolerance) return true;
    I_minus_A_ = -A_;
    I_minus_A_.diagonal().array() += 1.0;
    lu_newton_.compute(I_minus_A_);
    delta_.noalias() = lu_newton_.solve(r_);
    chi_trial_ = *chi + delta_;
    model_.Step(chi_trial_, u, r_);
    if ((r_ - chi_trial_).lpNorm<Eigen::Infinity>() < res) {
      *chi = chi_trial_;
    } else {
      *chi = next_;  // the contraction step
    }
  }
  return false;
}

void EquilibriumTracker::OutputAndSensitivity(const Eigen::VectorXd& chi, const Eigen::VectorXd& u) {
  y_.noalias() = c_chi_ * chi;
  y_ += b_y_;
  I_minus_A_ = -A_;
  I_minus_A_.diagonal().array() += 1.0;
  lu_chord_.compute(I_minus_A_);
  dchi_du_.noalias() = lu_chord_.solve(B_);
  dy_du_.noalias() = c_chi_ * dchi_du_;
  lu_input_.compute(dy_du_);
  u_jacobian_ = u;
}

void EquilibriumTracker::Refresh() {
  model_.StepJacobians(chi_cur_, u_cur_, next_, A_, B_);
  OutputAndSensitivity(chi_cur_, u_cur_);
}

// The chord (simplified Newton) iteration χ ← χ + (I − A_ref)⁻¹ (f(χ, u) − χ) with the factorisation
// at ū = u_jacobian_: from the first-order warm start it needs two or three model steps when ū moved
// a little, and no Jacobian. The residual f(χ, u) − χ is exact, so the fixed point is too; false when
// the iteration does not contract fast (the caller then takes full Newton steps).
bool EquilibriumTracker::ChordSteady(const Eigen::VectorXd& u, Eigen::VectorXd* chi) {
  double previous = std::numeric_limits<double>::infinity();
  for (int it = 0; it < 8; ++it) {
    model_.Step(*chi, u, next_);
    r_ = next_ - *chi;
    const double res = r_.lpNorm<Eigen::Infinity>();
    if (!std::isfinite(res)) return false;
    if (res <= kSteadyTolerance) return true;
    if (!(res < 0.5 * previous)) return false;
    previous = res;
    delta_.noalias() = lu_chord_.solve(r_);
    *chi += delta_;
  }
  return false;
}

bool EquilibriumTracker::SteadyAtTrial(bool* fresh) {
  step_trial_ = u_trial_ - u_cur_;
  // Warm start to first order: χ̄(ū + δ) ≈ χ̄(ū) + (dχ̄/dū) δ (the chord steps may move chi_trial_).
  chi_trial_ = chi_cur_;
  chi_trial_.noalias() += dchi_du_ * step_trial_;
  *fresh = false;
  if (ChordSteady(u_trial_, &chi_trial_)) return true;
  chi_trial_ = chi_cur_;
  chi_trial_.noalias() += dchi_du_ * step_trial_;
  *fresh = true;
  return SteadyFrom(u_trial_, &chi_trial_);
}

bool EquilibriumTracker::NewtonStep(const Eigen::VectorXd& y_bar, const Eigen::VectorXd& u_min,
                                    const Eigen::VectorXd& u_max, double* res) {
  y_res_ = y_bar - y_;
  step_.noalias() = lu_input_.solve(y_res_);
  at_bound_ = false;
  for (double t = 1.0; t > 1e-4; t *= 0.5) {
    u_trial_ = (u_cur_ + t * step_).cwiseMax(u_min).cwiseMin(u_max);
    if (u_trial_ == u_cur_) {  // the projected step is zero: ū sits at a bound
      at_bound_ = ((u_cur_.array() == u_min.array()) || (u_cur_.array() == u_max.array())).any();
      return false;
    }
    bool fresh = false;
    if (!SteadyAtTrial(&fresh)) continue;
    y_trial_.noalias() = c_chi_ * chi_trial_;
    y_trial_ += b_y_;
    const double r = (y_trial_ - y_bar).lpNorm<Eigen::Infinity>();
    if (!(r < *res)) continue;
    u_cur_ = u_trial_;
    chi_cur_ = chi_trial_;
    y_ = y_trial_;
    *res = r;
    if (fresh) OutputAndSensitivity(chi_cur_, u_cur_);  // A_, B_ are at χ̄(u_trial_)
    return true;
  }
  return false;
}

EquilibriumResult::Status EquilibriumTracker::Track(const Eigen::VectorXd& y_bar, const Eigen::VectorXd& u_min,
                                                    const Eigen::VectorXd& u_max, ModelEquilibrium* eq) {
  newton_steps_ = 0;
  at_bound_ = false;
  y_target_ = y_bar;
  // The last Track's result carries its output and derivatives: only another start is solved again.
  if (!(has_cache_ && eq->u == u_cur_ && eq->chi == chi_cur_)) {
    u_cur_ = eq->u;
    chi_cur_ = eq->chi;
    has_cache_ = false;
    if (!SteadyFrom(u_cur_, &chi_cur_)) {
      outcome_ = Outcome::kNoSteadyState;
      return EquilibriumResult::Status::kNoSteadyState;
    }
    OutputAndSensitivity(chi_cur_, u_cur_);
  }
  double res = (y_ - y_bar).lpNorm<Eigen::Infinity>();
  while (newton_steps_ < kMaxNewtonSteps && res > kOutputTolerance) {
    if (NewtonStep(y_bar, u_min, u_max, &res)) {
      ++newton_steps_;
    } else if (!at_bound_ && u_jacobian_ != u_cur_) {
      Refresh();  // the derivatives were a previous target's: take them here and try again
    } else {
      break;
    }
  }
  residual_ = res;
  if (res > kOutputTolerance && !at_bound_) {
    // Stalled inside the box: keep the previous target (*eq), and forget the iterate.
    has_cache_ = false;
    outcome_ = Outcome::kStalled;
    return EquilibriumResult::Status::kNoSteadyState;
  }
  // Keep the derivatives close to the target (the chord steps slow down as they age).
  if ((u_cur_ - u_jacobian_).lpNorm<Eigen::Infinity>() > kRefreshDistance) Refresh();
  eq->u = u_cur_;
  eq->chi = chi_cur_;
  eq->y = y_;
  has_cache_ = true;
  outcome_ = res <= kOutputTolerance ? Outcome::kReached : Outcome::kAtBound;
  return outcome_ == Outcome::kReached ? EquilibriumResult::Status::kFound : EquilibriumResult::Status::kUnreachable;
}

namespace {
/// "0.5" for one entry, "[0.5, -0.2]" for several.
std::string VectorText(const Eigen::VectorXd& v) {
  if (v.size() == 1) return Num(v[0]);
  std::string text = "[";
  for (Eigen::Index j = 0; j < v.size(); ++j) text += (j ? ", " : "") + Num(v[j]);
  return text + "]";
}
}  // namespace

std::string EquilibriumTracker::message() const {
  switch (outcome_) {
    case Outcome::kReached:
      return "";
    case Outcome::kAtBound:
      return "the output " + VectorText(y_target_) +
             " (normalised) is out of reach with ū in the bounds; "
             "the target is the nearest reachable equilibrium, ȳ = " +
             VectorText(y_) + " at ū = " + VectorText(u_cur_);
    case Outcome::kNoSteadyState:
      return "the model's steady state under ū = " + VectorText(u_cur_) + " did not converge; the target is kept";
    case Outcome::kStalled:
      return "Newton on ū stalled at ‖ȳ(ū) − ȳ‖∞ = " + Num(residual_) + " inside the input bounds; the target is kept";
  }
  return "";
}

}  // namespace issmpc::internal
