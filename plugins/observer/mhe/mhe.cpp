// observer/mhe: moving-horizon estimation (Rao, Rawlings & Mayne, IEEE TAC 48(2), 2003) on the state χ of a
// model of any class (the LSTM: [x; ξ], 2n_x), in the predictor form of observer.h's timing: the estimate
// held at sample k is χ̂(k|k−1); Update(u(k), y_m(k)) appends the sample to the window of the last M,
// solves the window's least-squares NLP (mhe_problem.h) with an `mpc_solver` plugin through the solver
// seam, takes the estimate ŝ(k|k) at the window's newest sample and predicts χ̂(k+1|k) = f(χ̂(k|k), u(k))
// (the process noise has mean 0).
//
// Arrival cost ‖s₀ − s̄₀‖²_{P⁻¹} at the window's start t₀: the prior s̄₀ is this observer's own prediction
// ŝ(t₀|t₀−1), made when sample t₀−1 was processed (the filtering prior), and P is
//   fixed: the initial covariance P₀, always;
//   ekf:   the extended Kalman filter's covariance carried along the window's start: when t₀ moves on,
//          P ← A (I − K H) P (I − K H)ᵀ Aᵀ + A K R Kᵀ Aᵀ + Q with H = C_s, K = P Hᵀ (H P Hᵀ + R)⁻¹ (Joseph
//          form) and A = ∂F/∂s at the last window's estimate of s(t₀), with the sample (u, y)(t₀) leaving.
// Before the window is full it starts at sample 0 with the prior χ̂(0) and P₀ (full-information
// estimation). On a linear model with the ekf arrival cost this is the Kalman filter exactly (the batch
// least squares of a window with the Kalman filter's prior ends at the filter's estimate):
// tests/mhe_test.cpp checks it to 1e-8. Offset-free (Observer::EnableOutputDisturbance) the state is
// s = [χ; d], d⁺ = d, y = g(χ) + d, as the ekf's. Warm start: the last solution shifted by one sample.
// docs/design-notes/mhe.md has the formulation and its measurements; everything is in normalised units.
#include <Eigen/Cholesky>
#include <cmath>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "issmpc/error.h"
#include "issmpc/model.h"
#include "issmpc/mpc.h"
#include "issmpc/observer.h"
#include "issmpc/options.h"
#include "issmpc/plugin.h"
#include "issmpc/text.h"
#include "mhe_problem.h"

namespace {

using issmpc::Num;
using issmpc::ObserverResult;
using issmpc::ObserverStatus;
using issmpc::OptionSpec;
using issmpc_mhe::MheProblem;

/// Where the model has no invariant box (RecurrentModel::StateBound is +inf), the window's initial state
/// is bounded by ±this (normalised units: a thousand times the data's range, never active for a sane model).
constexpr double kUnboundedState = 1e3;
/// The bound of the output disturbance d and of its noise (normalised units: the outputs span [−1, 1]).
constexpr double kDisturbanceBound = 2.0;

/// The options and their defaults; the schema takes its defaults from here. The noise options mean what
/// observer/ekf's of the same names mean, with the same defaults.
struct MheOptions {
  int horizon_steps = 10;                                  ///< M: samples in the window, in [1, 200]
  std::string decision_variables = "process_noise";        ///< "process_noise" (s₀ and w) or "initial_state" (s₀)
  std::string arrival_cost = "ekf";                        ///< "ekf" or "fixed"
  std::vector<double> process_noise_variance{1e-6};        ///< diag Q of χ (normalised²), > 0 (0: see Schema)
  std::vector<double> measurement_noise_variance{1.6e-4};  ///< diag R (normalised²), > 0
  std::vector<double> initial_covariance{0.1};             ///< diag P₀ (normalised²), > 0
  double output_disturbance_variance = 1e-5;               ///< offset-free: q_d (normalised²)
  double output_disturbance_initial_variance = 1e-2;       ///< offset-free: P₀ of d (normalised²), > 0
  std::string solver = "projected_newton";                 ///< the `mpc_solver` plugin of the window's NLP
  int solver_max_iterations = 30;                          ///< per update, ≥ 1
  double solver_tolerance = 1e-8;  ///< the solver's convergence tolerance, > 0 (the mpc section's default)
  double solver_max_time_s = 1.0;  ///< wall time of one window's solve, > 0
};

std::vector<OptionSpec> Schema() {
  const MheOptions d;
  return {
      OptionSpec::Int("horizon_steps", d.horizon_steps,
                      "M: the measurements in the moving window (the window of the latest M samples is solved at "
                      "every update; before M samples it holds all of them). In [1, 200].",
                      1, 200),
      OptionSpec::String("decision_variables", d.decision_variables,
                         "process_noise: the window's initial state and the process noise w_i of each step inside "
                         "the window (M state_dim variables), weighted by the inverse of process_noise_variance; "
                         "initial_state: the window's initial state only (state_dim variables; the model is "
                         "trusted inside the window, and process_noise_variance enters only the ekf arrival cost).",
                         {"process_noise", "initial_state"}),
      OptionSpec::String("arrival_cost", d.arrival_cost,
                         "Weight of the prior at the window's start: ekf (the extended Kalman filter's covariance "
                         "carried along the window's start; on a linear model the MHE is then the Kalman filter) or "
                         "fixed (initial_covariance, always). The prior is the observer's own earlier prediction.",
                         {"ekf", "fixed"}),
      OptionSpec::DoubleList(
          "process_noise_variance", d.process_noise_variance,
          "Diagonal of the process noise covariance Q of the model state chi (normalised units "
          "squared): one value for every state, or state_dim values. > 0, except with decision_variables: "
          "initial_state and arrival_cost: fixed (where 0 means a model without noise). As "
          "observer ekf's.",
          0.0, 1e6, 1),
      OptionSpec::DoubleList("measurement_noise_variance", d.measurement_noise_variance,
                             "Diagonal of the measurement noise covariance R (normalised output units squared): one "
                             "value for every output or n_y values. > 0. As observer ekf's "
                             "(docs/paper-notes.md#ekf-measurement-noise).",
                             1e-300, 1e6, 1),
      OptionSpec::DoubleList("initial_covariance", d.initial_covariance,
                             "Diagonal of P0, the covariance of the first prior chi_hat(0) (normalised units "
                             "squared), also used by Reset() and as the fixed arrival cost's: one value for every "
                             "state, or state_dim values. > 0. As observer ekf's.",
                             1e-300, 1e6, 1),
      OptionSpec::Double("output_disturbance_variance", d.output_disturbance_variance,
                         "Offset-free MPC only: variance q_d of the output disturbance's random walk d+ = d + w per "
                         "sample (normalised units squared). >= 0; > 0 with decision_variables: process_noise. As "
                         "observer ekf's.",
                         0.0, 1e6),
      OptionSpec::Double("output_disturbance_initial_variance", d.output_disturbance_initial_variance,
                         "Offset-free MPC only: initial variance of d (normalised units squared), also used by "
                         "Reset().",
                         0.0, 1e6, true),
      OptionSpec::String("solver", d.solver,
                         "The mpc_solver plugin that solves the window's bounded least-squares problem (with its "
                         "default options; Gauss-Newton Hessian): projected_newton (fastest here), ceres, ipopt or "
                         "nlopt."),
      OptionSpec::Int("solver_max_iterations", d.solver_max_iterations,
                      "Iterations of the solver per update. A solve that stops at this limit is used when it "
                      "lowered the cost from the warm start. In [1, 10000].",
                      1, 10000),
      OptionSpec::Double("solver_tolerance", d.solver_tolerance,
                         "Convergence tolerance of the solver (its own test, as the mpc section's tolerance). In "
                         "(0, 1).",
                         0.0, 1.0, true),
      OptionSpec::Double("solver_max_time_s", d.solver_max_time_s,
                         "Wall-time limit of one window's solve, in seconds; a solve over it is an observer "
                         "failure (the estimate is kept). In (0, 3600].",
                         0.0, 3600.0, true),
  };
}

ObserverResult Refusal(ObserverStatus status, std::string message) {
  ObserverResult r;
  r.status = status;
  r.message = std::move(message);
  return r;
}

class Mhe final : public issmpc::Observer {
 public:
  Mhe(const issmpc::Options& o, const issmpc::PluginRegistry& registry) {
    opt_.horizon_steps = static_cast<int>(o.GetInt("horizon_steps"));
    opt_.decision_variables = o.GetString("decision_variables");
    opt_.arrival_cost = o.GetString("arrival_cost");
    opt_.process_noise_variance = o.GetDoubleList("process_noise_variance");
    opt_.measurement_noise_variance = o.GetDoubleList("measurement_noise_variance");
    opt_.initial_covariance = o.GetDoubleList("initial_covariance");
    opt_.output_disturbance_variance = o.GetDouble("output_disturbance_variance");
    opt_.output_disturbance_initial_variance = o.GetDouble("output_disturbance_initial_variance");
    opt_.solver = o.GetString("solver");
    opt_.solver_max_iterations = static_cast<int>(o.GetInt("solver_max_iterations"));
    opt_.solver_tolerance = o.GetDouble("solver_tolerance");
    opt_.solver_max_time_s = o.GetDouble("solver_max_time_s");
    if (!registry.Has(issmpc::PluginCategory::kMpcSolver, opt_.solver)) {
      throw issmpc::InputError("observer mhe: option solver: " +
                               registry.UnknownPluginMessage(issmpc::PluginCategory::kMpcSolver, opt_.solver));
    }
    solver_ = registry.CreateWithDefaults<issmpc::MpcSolver>(opt_.solver);
    const std::string refused = solver_->CheckHessianSupport(false);
    if (!refused.empty()) {
      throw issmpc::InputError("observer mhe: option solver = " + opt_.solver +
                               " cannot solve the window's problem, which has a Gauss-Newton Hessian only: " + refused);
    }
    budget_.max_iterations = opt_.solver_max_iterations;
    budget_.tolerance = opt_.solver_tolerance;
    budget_.max_time_s = opt_.solver_max_time_s;
  }

 private:
  bool process_noise() const { return opt_.decision_variables == "process_noise"; }

  std::vector<std::pair<issmpc::PluginCategory, std::string>> DoInnerPlugins() const override {
    return {{issmpc::PluginCategory::kMpcSolver, opt_.solver}};
  }

  ObserverResult DoInitialize(const issmpc::RecurrentModel& model, issmpc::ObserverDesign* design) override {
    const int nx = model.state_dim(), ny = model.ny();
    for (const std::string& bad :
         {issmpc::ExpandDiagonalOption("mhe", "process_noise_variance", opt_.process_noise_variance, nx,
                                       "state (state_dim)", &q_chi_),
          issmpc::ExpandDiagonalOption("mhe", "measurement_noise_variance", opt_.measurement_noise_variance, ny,
                                       "output (n_y)", &r_),
          issmpc::ExpandDiagonalOption("mhe", "initial_covariance", opt_.initial_covariance, nx, "state (state_dim)",
                                       &p0_chi_)}) {
      if (!bad.empty()) return Refusal(ObserverStatus::kInvalidInput, bad);
    }
    if (opt_.arrival_cost == "ekf" && !(q_chi_.minCoeff() > 0)) {
      return Refusal(ObserverStatus::kInvalidInput,
                     "mhe: option process_noise_variance has a 0 entry, but arrival_cost: ekf adds it to the arrival "
                     "cost's covariance, which collapses without it (it becomes singular as the window moves on); "
                     "give values > 0, or arrival_cost: fixed");
    }
    if (process_noise() && !(q_chi_.minCoeff() > 0)) {
      return Refusal(ObserverStatus::kInvalidInput,
                     "mhe: option process_noise_variance has a 0 entry, but decision_variables: process_noise "
                     "weighs the process noise by its inverse; give values > 0, or decision_variables: "
                     "initial_state for a window without process noise");
    }
    Eigen::VectorXd box = Eigen::VectorXd::Constant(nx, kUnboundedState);
    if (model.Has(issmpc::ModelCapability::kInvariantBox)) box = model.StateBound(1.0).cwiseMin(kUnboundedState);
    box_chi_ = box;
    Build(model, 0);
    design->description =
        "moving-horizon estimation on chi (predictor form): M = " + std::to_string(opt_.horizon_steps) +
        ", decisions " + opt_.decision_variables + ", arrival cost " + opt_.arrival_cost + ", solver " + opt_.solver +
        " (Gauss-Newton); Q = " + Num(q_chi_.maxCoeff()) + ", R = " + Num(r_.maxCoeff()) +
        ", P0 = " + Num(p0_chi_.maxCoeff()) + " (max)";
    design->values = {{"horizon_steps", static_cast<double>(opt_.horizon_steps)},
                      {"decision_variables_max", static_cast<double>(process_noise() ? nx * opt_.horizon_steps : nx)},
                      {"process_noise_variance_max", q_chi_.maxCoeff()},
                      {"measurement_noise_variance_max", r_.maxCoeff()},
                      {"initial_covariance_max", p0_chi_.maxCoeff()}};
    return {};
  }

  /// The window's problem and the work arrays for s = [χ; d] with `nd` entries of d (0 or n_y).
  void Build(const issmpc::RecurrentModel& model, int nd) {
    const int nx = model.state_dim(), n = nx + nd, m = opt_.horizon_steps;
    problem_ = std::make_unique<MheProblem>(model, m, process_noise(), nd);
    Eigen::VectorXd q(n), p0(n), box(n);
    q << q_chi_, Eigen::VectorXd::Constant(nd, opt_.output_disturbance_variance);
    p0 << p0_chi_, Eigen::VectorXd::Constant(nd, opt_.output_disturbance_initial_variance);
    box << box_chi_, Eigen::VectorXd::Constant(nd, kDisturbanceBound);
    Q_ = q.asDiagonal();
    P0_ = p0.asDiagonal();
    R_ = r_.asDiagonal();
    problem_->SetWeights(r_.cwiseSqrt().cwiseInverse(), process_noise() ? q.cwiseSqrt().cwiseInverse() : q);
    problem_->SetBounds(-box, box, 2.0 * box);  // w: within the box's width
    arrival_kernel_ = model.MakeHorizonKernel(1);
    H_ = problem_->output_matrix();  // C_s = [C_χ  I]
    const int ny = model.ny(), nz_max = process_noise() ? n * m : n;
    P_.resize(n, n);
    Pw_.resize(n, n);
    T_.resize(n, n);
    IKH_.resize(n, n);
    Fs_ = Eigen::MatrixXd::Identity(n, n);
    B_.resize(nx, model.nu());
    HP_.resize(ny, n);
    KT_.resize(ny, n);
    RKT_.resize(ny, n);
    S_.resize(ny, ny);
    inv_factor_.resize(n, n);
    llt_s_.compute(Eigen::MatrixXd::Identity(ny, ny));  // sizes the factors (and sets their status)
    llt_p_.compute(Eigen::MatrixXd::Identity(n, n));
    priors_.resize(n, m + 1);
    s_.resize(n);
    next_.resize(nx);
    z_start_.resize(nz_max);
    z_prev_.resize(nz_max);
    A_.resize(nx, nx);
    result_.z.resize(nz_max);
    d_hat_ = Eigen::VectorXd::Zero(nd);
    nd_ = nd;
  }

  ObserverResult DoEnableOutputDisturbance() override {
    if (nd_ > 0) return {};
    if (process_noise() && !(opt_.output_disturbance_variance > 0)) {
      return Refusal(ObserverStatus::kInvalidInput,
                     "mhe: option output_disturbance_variance is 0, but decision_variables: process_noise weighs the "
                     "disturbance's noise by its inverse; give a value > 0, or decision_variables: initial_state");
    }
    Build(model(), model().ny());
    Restart(state());
    return {};
  }
  const Eigen::VectorXd* DoOutputDisturbance() const override { return nd_ > 0 ? &d_hat_ : nullptr; }

  void DoReset(const Eigen::VectorXd& chi0) override { Restart(chi0); }

  /// An empty window with the prior [χ̂₀; 0] and P₀.
  void Restart(const Eigen::VectorXd& chi0) {
    problem_->Clear();
    P_ = P0_;
    s_.head(chi0.size()) = chi0;
    s_.tail(nd_).setZero();
    d_hat_.setZero();
    SetArrival(s_);
    prior_count_ = 0;
    prior_first_ = 0;
  }

  /// L_P⁻¹ of the current P_ and the prior; false when P_ is not positive definite.
  bool SetArrival(const Eigen::Ref<const Eigen::VectorXd>& prior) {
    llt_p_.compute(P_);
    if (llt_p_.info() != Eigen::Success) return false;
    inv_factor_.setIdentity();
    llt_p_.matrixL().solveInPlace(inv_factor_);
    problem_->SetArrival(prior, inv_factor_);
    return true;
  }

  ObserverResult DoUpdate(const Eigen::VectorXd& u, const Eigen::VectorXd& y_measured, const Eigen::VectorXd& /*y_hat*/,
                          Eigen::VectorXd* chi) override;
  ObserverResult Slide();
  void WarmStart(bool slid);
  bool Accept();

  static ObserverResult Failure(const std::string& what) {
    return Refusal(ObserverStatus::kNumericalFailure,
                   "mhe: " + what + "; the previous estimate is kept (the window keeps the sample)");
  }

  MheOptions opt_;
  std::unique_ptr<issmpc::MpcSolver> solver_;
  issmpc::MpcSolverBudget budget_;
  std::unique_ptr<MheProblem> problem_;
  std::unique_ptr<issmpc::ModelHorizonKernel> arrival_kernel_;  // A = ∂f/∂χ for the ekf arrival cost
  issmpc::MpcSolveResult result_;
  int nd_ = 0;  // entries of d in s (0, or n_y offset-free)
  // z_start_: the warm start being built (longest window); z0_: it, sized for the solver; z_prev_: the solution.
  Eigen::VectorXd q_chi_, r_, p0_chi_, box_chi_, s_, next_, z_start_, z0_, z_prev_, d_hat_;
  Eigen::MatrixXd Q_, R_, P0_, H_, P_, Pw_, T_, IKH_, Fs_, A_, B_, HP_, KT_, RKT_, S_, inv_factor_;
  Eigen::LLT<Eigen::MatrixXd> llt_s_, llt_p_;
  Eigen::MatrixXd priors_;  // ring of the predictions ŝ(j+1|j) still ahead of the window's start
  int prior_first_ = 0, prior_count_ = 0;
};

ObserverResult Mhe::DoUpdate(const Eigen::VectorXd& u, const Eigen::VectorXd& y_measured,
                             const Eigen::VectorXd& /*y_hat*/, Eigen::VectorXd* chi) {
  const bool full = problem_->window() == problem_->max_window();
  if (full) {
    ObserverResult slid = Slide();
    if (!slid.ok()) return slid;
  }
  WarmStart(full);
  problem_->Push(u, y_measured);
  z0_ = z_start_.head(problem_->num_variables());  // reallocates only while the window grows
  solver_->Solve(*problem_, z0_, budget_, &result_);
  const bool accepted = Accept();
  const int nz = problem_->num_variables();
  if (accepted) {
    z_prev_.head(nz) = result_.z;
  } else {
    z_prev_.head(nz) = z0_;
  }
  problem_->LastState(z_prev_.data(), s_);
  const int nx = static_cast<int>(next_.size());
  model().Step(s_.head(nx), u, next_);
  const int slot = (prior_first_ + prior_count_) % static_cast<int>(priors_.cols());
  priors_.col(slot).head(nx) = next_;
  priors_.col(slot).tail(nd_) = s_.tail(nd_);
  ++prior_count_;
  if (!accepted) {
    return Failure(std::string("the window's solve by ") + opt_.solver + " was not usable (" +
                   issmpc::ToString(result_.status) + ": " + result_.message + ")");
  }
  if (!next_.allFinite()) return Failure("the estimate became non-finite");
  *chi = next_;
  d_hat_ = s_.tail(nd_);
  return {};
}

/// The window's start moves from t₀ to t₀ + 1: the prior becomes ŝ(t₀+1|t₀), and the ekf arrival cost
/// carries P over sample t₀ (measurement update with y(t₀), time update with A at the last estimate of s(t₀)).
ObserverResult Mhe::Slide() {
  if (prior_count_ == 0) return Failure("no prediction for the window's new start (internal)");
  const auto prior = priors_.col(prior_first_);
  if (opt_.arrival_cost == "ekf") {
    HP_.noalias() = H_ * P_;
    S_.noalias() = HP_ * H_.transpose();
    S_ += R_;
    llt_s_.compute(S_);
    if (llt_s_.info() != Eigen::Success) return Failure("the arrival cost's H P H' + R is not positive definite");
    KT_ = HP_;
    llt_s_.solveInPlace(KT_);  // Kᵀ = S⁻¹ H P
    IKH_.setIdentity();
    IKH_.noalias() -= KT_.transpose() * H_;
    T_.noalias() = IKH_ * P_;
    Pw_.noalias() = T_ * IKH_.transpose();
    RKT_.noalias() = R_ * KT_;
    Pw_.noalias() += KT_.transpose() * RKT_;  // P(t₀|t₀), Joseph form
    const int nx = static_cast<int>(next_.size());
    // The last window's estimate of s(t₀) (z_prev_'s head: the window is full, so it was solved before).
    arrival_kernel_->ForwardJacobians(0, z_prev_.data(), problem_->oldest_input().data(), next_.data(), A_.data(),
                                      B_.data());
    Fs_.topLeftCorner(nx, nx) = A_;  // F_s = diag(A, I)
    T_.noalias() = Fs_ * Pw_;
    P_.noalias() = T_ * Fs_.transpose();
    P_ += Q_;
    for (int c = 0; c < P_.cols(); ++c) {  // symmetrise in place (no temporary)
      for (int r = c + 1; r < P_.rows(); ++r) P_(r, c) = P_(c, r) = 0.5 * (P_(r, c) + P_(c, r));
    }
  }
  if (!SetArrival(prior)) return Failure("the arrival cost's covariance is not positive definite");
  prior_first_ = (prior_first_ + 1) % static_cast<int>(priors_.cols());
  --prior_count_;
  return {};
}

/// z0_ for the window after Push: the last solution shifted by one sample when the window slid (s₀ ← s₁,
/// w_i ← w_{i+1}, the newest w = 0), extended by w = 0 when it grew, the prior on the first update.
void Mhe::WarmStart(bool slid) {
  const int n = problem_->filter_dim();
  const int nz_old = problem_->window() == 0 ? 0 : problem_->num_variables();
  if (nz_old == 0) {  // an empty window (after Restart): no solution yet
    z_start_.setZero();
    z_start_.head(n) = s_;  // Restart's prior
    return;
  }
  if (!slid) {
    z_start_.head(nz_old) = z_prev_.head(nz_old);
    if (problem_->process_noise()) z_start_.segment(nz_old, n).setZero();
    return;
  }
  problem_->SecondState(z_prev_.data(), z_start_.head(n));
  if (problem_->process_noise()) {
    const int moved = nz_old - 2 * n;  // w₁ … w_{L−2}
    for (int i = 0; i < moved; ++i) z_start_[n + i] = z_prev_[2 * n + i];
    z_start_.segment(nz_old - n, n).setZero();
  }
}

/// The solver's point is used when usable, or when it stopped at the iteration limit with a lower cost.
bool Mhe::Accept() {
  if (result_.usable()) return true;
  if (result_.status != issmpc::MpcSolveStatus::kIterationLimit || !result_.z.allFinite()) return false;
  const double start = problem_->Cost(z0_.data(), nullptr);
  return result_.objective <= start;
}

}  // namespace

ISSMPC_PLUGIN_ENTRY(registrar) {
  issmpc::PluginDescriptor descriptor;
  descriptor.name = "mhe";
  descriptor.category = issmpc::PluginCategory::kObserver;
  descriptor.description =
      "Moving-horizon estimation on the model state chi, any class (a window of the last M samples, initial state "
      "and process noise as decisions, EKF or fixed arrival cost), solved by an mpc_solver plugin";
  descriptor.options = Schema();
  const issmpc::PluginRegistry* registry = &registrar.registry();  // outlives its factories (plugin.h)
  registrar.AddFactory(std::move(descriptor), [registry](const issmpc::Options& o) {
    return std::unique_ptr<issmpc::PluginObject>(static_cast<issmpc::Observer*>(new Mhe(o, *registry)));
  });
}
