// MpcController (mpc.h): the receding-horizon law of eq. (mpc:receiding), u(k) = u(k|k), on the
// MpcProblem of eqs. (mpc:fist_mpc)–(mpc:costfunction) with the terminal weight of eq.
// (mpc:P_matrix) (q = λ_max(Q), docs/paper-notes.md#terminal-weight) for the LSTM, or the class's
// own / the default terminal ingredient for other classes (ComputeModelTerminalWeight,
// docs/models.md#terminal-ingredient). Each step warm-starts the solver from the
// previous plan shifted by one move, and never aborts on a solver failure: it applies the next move
// of the previous plan (the same shifted plan, whose cost the stability argument bounds) and says so.
#include <exception>
#include <memory>
#include <stdexcept>
#include <string>

#include "equilibrium_tracker.h"
#include "issmpc/error.h"
#include "issmpc/mpc.h"

namespace issmpc {

struct MpcController::Impl {
  std::unique_ptr<RecurrentModel> model;
  MpcSettings settings;
  TerminalWeight terminal;
  std::unique_ptr<MpcProblem> problem;
  MpcSolver* solver = nullptr;
  MpcSolverBudget budget;
  ModelEquilibrium equilibrium;
  Eigen::VectorXd setpoint, shifted_setpoint;             // ȳ of SetSetpoint; ȳ − d̂ (offset-free)
  std::unique_ptr<internal::EquilibriumTracker> tracker;  // made at the first SetOutputDisturbance
  bool has_target = false, has_plan = false;
  Eigen::VectorXd plan, z0;  // U(k|k) and the warm start of the next solve (N·n_u)
  MpcSolveResult result;     // reused: its storage survives from step to step
};

MpcController::MpcController(const RecurrentModel& model, MpcSettings settings, MpcSolver* solver,
                             MpcSolverBudget budget)
    : impl_(std::make_unique<Impl>()) {
  Impl& m = *impl_;
  if (solver == nullptr)
    throw std::invalid_argument("the MPC controller needs an mpc_solver plugin instance (got none)");
  const std::string error = settings.Complete(model);
  if (!error.empty()) throw InputError(error);
  const std::string budget_error = budget.Validate();
  if (!budget_error.empty()) throw std::invalid_argument("mpc solver budget: " + budget_error);
  // The class's own terminal weight (the LSTM's throws InputError when ρ(A_δ) ≥ 1: not δISS), or
  // the default's placeholder until the first set-point.
  m.terminal = ComputeModelTerminalWeight(model, settings.Q, nullptr);
  m.model = model.Clone();
  m.settings = settings;
  m.problem = std::make_unique<MpcProblem>(model, std::move(settings), m.terminal);
  m.solver = solver;
  m.budget = budget;
  const int nz = m.problem->num_variables();
  m.plan.resize(0);
  m.z0 = Eigen::VectorXd::Zero(nz);
  m.result.z = Eigen::VectorXd::Zero(nz);
  m.result.message.reserve(256);
}

MpcController::~MpcController() = default;

const TerminalWeight& MpcController::terminal_weight() const { return impl_->terminal; }
const MpcProblem& MpcController::problem() const { return *impl_->problem; }
const ModelEquilibrium& MpcController::equilibrium() const { return impl_->equilibrium; }
const Eigen::VectorXd& MpcController::plan() const { return impl_->plan; }

const ModelEquilibrium& MpcController::SetSetpoint(const Eigen::VectorXd& y_bar_requested) {
  Impl& m = *impl_;
  // With output bounds the target is the set-point projected into the band (a target outside it
  // would pull the prediction against the constraints for ever).
  Eigen::VectorXd y_bar = y_bar_requested;
  if (m.settings.y_min.size() == y_bar.size()) y_bar = y_bar.cwiseMax(m.settings.y_min);
  if (m.settings.y_max.size() == y_bar.size()) y_bar = y_bar.cwiseMin(m.settings.y_max);
  ModelEquilibrium eq = ComputeEquilibrium(*m.model, y_bar, m.settings.u_min, m.settings.u_max);
  if (m.terminal.depends_on_target) {  // the default ingredient: at this target's linearisation
    m.terminal = ComputeModelTerminalWeight(*m.model, m.problem->settings().Q, &eq);
    m.problem->SetTerminalWeight(m.terminal);
  }
  m.problem->SetTarget(eq);
  m.equilibrium = std::move(eq);
  m.setpoint = y_bar;
  m.has_target = true;
  // The plan is kept as the warm start; it already lies within the (unchanged) bounds.
  return m.equilibrium;
}

EquilibriumResult::Status MpcController::SetOutputDisturbance(const Eigen::VectorXd& d_hat, std::string* message) {
  Impl& m = *impl_;
  if (!m.has_target)
    throw std::logic_error("MpcController::SetOutputDisturbance: no set-point yet; call SetSetpoint(ȳ) first");
  if (d_hat.size() != m.model->ny() || !d_hat.allFinite()) {
    throw std::invalid_argument(
        "MpcController::SetOutputDisturbance: d̂ must have n_y = " + std::to_string(m.model->ny()) + " finite entries");
  }
  if (!m.tracker) m.tracker = std::make_unique<internal::EquilibriumTracker>(*m.model);
  m.shifted_setpoint = m.setpoint - d_hat;
  const EquilibriumResult::Status status =
      m.tracker->Track(m.shifted_setpoint, m.settings.u_min, m.settings.u_max, &m.equilibrium);
  if (status != EquilibriumResult::Status::kNoSteadyState) m.problem->SetTarget(m.equilibrium);
  m.problem->SetOutputOffset(d_hat);  // the output bounds hold for the plant's estimate y + d̂
  if (message != nullptr) *message = m.tracker->message();
  return status;
}

std::string MpcController::TargetMessage() const { return impl_->tracker ? impl_->tracker->message() : ""; }

void MpcController::Step(const Eigen::VectorXd& chi_hat, MpcStepRecord* record) {
  Impl& m = *impl_;
  if (record == nullptr) throw std::invalid_argument("MpcController::Step: record must not be null");
  if (!m.has_target) throw std::logic_error("MpcController::Step: no set-point yet; call SetSetpoint(ȳ) first");
  m.problem->SetInitialState(chi_hat);  // std::invalid_argument on a wrong size or a non-finite estimate
  const int N = m.problem->horizon_steps(), nu = m.model->nu(), nz = N * nu;

  // Warm start: [u(k|k−1), …, u(k+N−2|k−1), u(k+N−2|k−1)] — the previous plan U(k−1|k−1) shifted by
  // one move with its last move repeated — or ū repeated when there is no plan yet.
  if (m.has_plan) {
    m.z0.head(nz - nu) = m.plan.tail(nz - nu);
    m.z0.tail(nu) = m.plan.tail(nu);
  } else {
    for (int i = 0; i < N; ++i) m.z0.segment(i * nu, nu) = m.equilibrium.u;
  }
  m.z0 = m.z0.cwiseMax(m.problem->lower()).cwiseMin(m.problem->upper());

  MpcSolveResult& r = m.result;
  try {
    m.solver->Solve(*m.problem, m.z0, m.budget, &r);
  } catch (const std::exception& e) {  // Solve() promises not to throw; a plugin bug must not stop the loop
    r.status = MpcSolveStatus::kFailed;
    r.message = std::string("the solver threw: ") + e.what();
  } catch (...) {
    r.status = MpcSolveStatus::kFailed;
    r.message = "the solver threw a non-standard exception";
  }
  const bool usable = r.usable() && r.z.size() == nz && r.z.allFinite();
  record->status = r.status;
  record->iterations = r.iterations;
  record->solve_time_s = r.solve_time_s;
  if (usable) {
    m.plan = r.z;
    record->fallback = false;
    record->objective = r.objective;
    record->message.clear();
  } else {
    // Fallback: the shifted previous plan (feasible: it is within the bounds) becomes the plan, so
    // that consecutive failures keep walking along the last good solution.
    m.plan = m.z0;
    record->fallback = true;
    record->objective = m.problem->Cost(m.plan.data(), nullptr);  // J of the plan actually applied
    if (r.status == MpcSolveStatus::kSolved || r.status == MpcSolveStatus::kAcceptable) {
      record->message = "the solver reported " + std::string(ToString(r.status)) + " but its point is not finite";
    } else if (r.message.empty()) {
      record->message = std::string("solver status ") + ToString(r.status);
    } else {
      record->message = r.message;
    }
  }
  m.has_plan = true;
  record->u = m.plan.head(nu);  // eq. (mpc:receiding): u(k) = u(k|k)
}

}  // namespace issmpc
