// EquilibriumTracker (equilibrium_tracker.h): the offset-free MPC's moving target.
#include "equilibrium_tracker.h"

#include <cmath>

#include "issmpc/text.h"

namespace issmpc::internal {
namespace {
constexpr double kSteadyTolerance = 1e-12;  // ‖f(χ, u) − χ‖∞, as FindEquilibrium's steady states
constexpr double kOutputTolerance = 1e-10;  // ‖ȳ(ū) − y_bar‖∞ of a target that was reached
constexpr int kMaxNewtonSteps = 20;
}  // namespace

EquilibriumTracker::EquilibriumTracker(const RecurrentModel& model) : model_(model) {
  const int d = model.state_dim(), nu = model.nu(), ny = model.ny();
  model.OutputMap(&c_chi_, &b_y_);
  A_.resize(d, d);
  B_.resize(d, nu);
  I_minus_A_.resize(d, d);
  dchi_du_.resize(d, nu);
  dy_du_.resize(ny, nu);
  next_.resize(d);
  r_.resize(d);
  delta_.resize(d);
  y_.resize(ny);
  y_trial_.resize(ny);
  step_.resize(nu);
  u_cur_.resize(nu);
  u_trial_.resize(nu);
  chi_cur_.resize(d);
  chi_trial_.resize(d);
  lu_state_ = Eigen::PartialPivLU<Eigen::MatrixXd>(d);
  lu_input_ = Eigen::PartialPivLU<Eigen::MatrixXd>(nu);
  message_.reserve(256);
}

// Newton on f(χ, u) − χ = 0 from a warm start (one or two steps when the input moved a little); a
// step that does not reduce the residual is replaced by a contraction step χ ← f(χ, u), which
// converges for a δISS model from anywhere (Thm 2). On return A_, B_ are the Jacobians at χ̄.
bool EquilibriumTracker::SteadyFrom(const Eigen::VectorXd& u, Eigen::VectorXd* chi) {
  for (int it = 0; it < 2000; ++it) {
    model_.StepJacobians(*chi, u, next_, A_, B_);
    r_ = next_ - *chi;
    const double res = r_.lpNorm<Eigen::Infinity>();
    if (!std::isfinite(res)) return false;
    if (res <= kSteadyTolerance) return true;
    I_minus_A_ = -A_;
    I_minus_A_.diagonal().array() += 1.0;
    lu_state_.compute(I_minus_A_);
    delta_.noalias() = lu_state_.solve(r_);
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

void EquilibriumTracker::OutputAndSensitivity(const Eigen::VectorXd& chi, const Eigen::VectorXd& /*u*/) {
  y_.noalias() = c_chi_ * chi;
  y_ += b_y_;
  I_minus_A_ = -A_;
  I_minus_A_.diagonal().array() += 1.0;
  lu_state_.compute(I_minus_A_);
  dchi_du_.noalias() = lu_state_.solve(B_);
  dy_du_.noalias() = c_chi_ * dchi_du_;
}

EquilibriumResult::Status EquilibriumTracker::Track(const Eigen::VectorXd& y_bar, const Eigen::VectorXd& u_min,
                                                   const Eigen::VectorXd& u_max, ModelEquilibrium* eq) {
  newton_steps_ = 0;
  message_.clear();
  u_cur_ = eq->u;
  chi_cur_ = eq->chi;
  if (!SteadyFrom(u_cur_, &chi_cur_)) {
    message_ = "the model's steady state under ū = " + Num(u_cur_[0]) + " did not converge";
    return EquilibriumResult::Status::kNoSteadyState;
  }
  OutputAndSensitivity(chi_cur_, u_cur_);
  double res = (y_ - y_bar).lpNorm<Eigen::Infinity>();
  while (newton_steps_ < kMaxNewtonSteps && res > kOutputTolerance) {
    lu_input_.compute(dy_du_);
    r_.head(y_.size()) = y_bar - y_;
    step_.noalias() = lu_input_.solve(r_.head(y_.size()));
    bool improved = false;
    for (double t = 1.0; t > 1e-4 && !improved; t *= 0.5) {
      u_trial_ = (u_cur_ + t * step_).cwiseMax(u_min).cwiseMin(u_max);
      if (u_trial_ == u_cur_) break;  // the projected step is zero: ū sits at a bound
      chi_trial_ = chi_cur_;
      if (!SteadyFrom(u_trial_, &chi_trial_)) continue;
      y_trial_.noalias() = c_chi_ * chi_trial_;
      y_trial_ += b_y_;
      const double r = (y_trial_ - y_bar).lpNorm<Eigen::Infinity>();
      if (!(r < res)) continue;
      u_cur_ = u_trial_;
      chi_cur_ = chi_trial_;
      res = r;
      OutputAndSensitivity(chi_cur_, u_cur_);  // A_, B_ are at χ̄(u_trial_)
      improved = true;
    }
    if (!improved) break;
    ++newton_steps_;
  }
  eq->u = u_cur_;
  eq->chi = chi_cur_;
  eq->y = y_;
  if (res <= kOutputTolerance) return EquilibriumResult::Status::kFound;
  message_ = "the output " + Num(y_bar[0]) + " (normalised) is out of reach with ū in the bounds; the target is the "
             "nearest reachable equilibrium, ȳ = " + Num(y_[0]) + " at ū = " + Num(u_cur_[0]);
  return EquilibriumResult::Status::kUnreachable;
}

}  // namespace issmpc::internal
