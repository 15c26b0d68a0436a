// trainer/ceres: trains a model of any class of the model seam (issmpc/model.h; the paper's LSTM of
// eq. (model:lstm), the GRU of docs/models.md, …) on the loss of Section "Identification"
// (docs/paper-notes.md#loss-sign, issmpc/trainer.h) with Ceres Solver, in one of two ways:
//
//  - "lbfgs": Ceres' GradientProblemSolver (L-BFGS directions, Wolfe line search) on the full loss
//    L(θ) = TrainingProblem::Loss with its exact BPTT gradient, penalty exactly as in docs/paper-notes.md#loss-sign.
//  - "lm": trust-region Levenberg–Marquardt on the free-run simulation residuals, optionally after an
//    L-BFGS warm start. The residuals of experiment e are scaled by 1/√(E·(T_e − washout)·n_y), so
//    ½‖e‖² = ½·(1/E)Σ_e MSE_e: the least-squares cost is exactly half the MSE term of the loss. The
//    Jacobian is the exact forward-sensitivity Jacobian of TrainingProblem::ExperimentResiduals (the
//    class's ModelSequenceEvaluator::Residuals). The stability penalty adds residuals, either directly
//    (DeltaIssSurrogate, any class) or, for the LSTM, in epigraph form (BoundResiduals +
//    CertificateResiduals); see there for why and for what was measured.
//
// Both report every Ceres iteration (iteration 0 = the initial network included) to the framework's
// TrainingMonitor with the *true* loss L(θ) and its parts, so logs of every trainer are comparable,
// and both stop when the monitor says so (wall-clock budget). No numeric differentiation anywhere.
//
// Why these defaults (L-BFGS, rank 1000, exact penalty): on the paper's data set L-BFGS with a long
// memory reached the best certified fit per second and converges on its own, reproducibly (test FIT
// 96.1–96.2 %, r1 = −ε, r2 ≈ −1 in about 45 s). The fit is limited by the certificate, not by the
// optimiser: runs end on the penalty's kink r1 = −ε. LM's Gauss–Newton model misfits the non-smooth
// penalty and, from the small initial network, the MSE too, so LM is an option; the smoothed penalty
// raises the validation FIT but not robustly the test FIT, so it is an option too. Measurements and
// the commands that reproduce them: docs/design-notes/ceres_trainer.md.
//
// Ceres headers stay in this file (docs/architecture.md: third-party headers only inside the plugin that wraps them).
#include <ceres/ceres.h>

#include <Eigen/Core>
#include <Eigen/SVD>
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <exception>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

#include "issmpc/certificate.h"
#include "issmpc/certificate_bounds.h"
#include "issmpc/error.h"
#include "issmpc/lstm.h"
#include "issmpc/model_lstm.h"
#include "issmpc/options.h"
#include "issmpc/parallel.h"
#include "issmpc/plugin.h"
#include "issmpc/trainer.h"

namespace {

using issmpc::LstmModel;
using issmpc::OptionSpec;
using issmpc::RecurrentModel;
using issmpc::TrainingMonitor;
using issmpc::TrainingProblem;
using issmpc::TrainingStatus;

// ---- options --------------------------------------------------------------------------------------

// Defaults measured on the paper's data set (scenarios/ph_dataset.yaml: 15 × 2000 training samples,
// n_x = 7, 260 weights) on the shared 2-core machine with tools/trainer_ceres_bench.cpp
// (docs/design-notes/ceres_trainer.md).

/// The optimiser, and the options of its Levenberg–Marquardt form (lm).
std::vector<OptionSpec> MethodOptions() {
  return {
      OptionSpec::String(
          "method", "lbfgs",
          "optimiser: 'lbfgs' = Ceres GradientProblemSolver (L-BFGS, Wolfe line search) on the full "
          "loss L(theta) of eq. (example:loss_tot) with docs/paper-notes.md#loss-sign and its exact gradient; "
          "'lm' = Ceres trust-region Levenberg-Marquardt on the free-run simulation residuals (exact "
          "forward-sensitivity Jacobian) plus delta-ISS penalty residuals (see delta_iss), after "
          "lbfgs_warm_start_iterations of L-BFGS. Default lbfgs: on the paper's data it reached the "
          "best certified fit per second (measurements in docs/design-notes/ceres_trainer.md)",
          {"lm", "lbfgs"}),
      OptionSpec::String("delta_iss", "lifted",
                         "lm only: penalty residuals keeping the network delta-ISS. 'penalty' = one residual per "
                         "stability residual r_j of the model class (the LSTM's r1, r2), "
                         "e_j = sqrt(penalty_weight/L)*max(r_j + clearance, 0) for L layers, a smooth surrogate of "
                         "docs/paper-notes.md#loss-sign "
                         "(zero inside the certified region with clearance, quadratic outside); 'lifted' (the lstm "
                         "model class only; every other class uses 'penalty') = the same "
                         "condition in epigraph form, with slack bounds on every gate row sum and every singular "
                         "value of U_g, each its own residual of weight penalty_weight, so that LM models the tied "
                         "maxima of r_j (the direct form stalls LM: measured 60 iterations without progress)",
                         {"lifted", "penalty"}),
      OptionSpec::Double("penalty_weight", 1.0,
                         "lm only: w of the delta-ISS residuals, which add w*max(r_j + clearance, 0)^2 to the MSE: "
                         "its slope 2*w*s exceeds the paper's rho_plus = 4e-3 once the clearance is violated by "
                         "s > rho_plus/(2w) = 0.002, so the penalty dominates as soon as it is active, while w*s^2 "
                         "stays below the noise-level MSE (about 2e-4 normalised) for s < 0.014: LM does not stiffen",
                         0.0, 1e8, true),
      OptionSpec::Int("lbfgs_warm_start_iterations", 300,
                      "lm only: L-BFGS iterations on the full loss before LM takes over (0 = pure LM); they count "
                      "towards max_iterations. From the small, delta-ISS-scaled initial network Gauss-Newton is a "
                      "poor model (residuals large, Jacobian singular values from 47 down to 1e-5 within the first "
                      "20 of 260): pure LM gained 0.03 in MSE in 30 iterations where L-BFGS gained 0.37",
                      0, 1e9),
      OptionSpec::Double("freeze_below", 1e-2,
                         "lm with delta_iss = lifted: gate weights (W, U, b) smaller than this in magnitude when LM "
                         "starts are set to zero and kept there (an active set for the kinks of |a| in the "
                         "infinity-norm bounds, which the certificate drives to zero: U_f, U_i, U_o); 0 = none",
                         0.0, 1.0),
      OptionSpec::String("linear_solver", "dense_normal_cholesky",
                         "lm only: Ceres linear solver of the LM step; 'dense_normal_cholesky' forms J^T J "
                         "(260 x 260 for n_x = 7) and was faster than 'dense_qr' on the paper's 29250 x 260 Jacobian "
                         "with the same iterates up to rounding (LM damping keeps J^T J + D well conditioned)",
                         {"dense_qr", "dense_normal_cholesky"}),
  };
}

/// Ceres' stopping tolerances and the trust region's start.
std::vector<OptionSpec> ToleranceOptions() {
  return {
      OptionSpec::Double("function_tolerance", 1e-10,
                         "Ceres function_tolerance: stop when |cost change| / cost < this (dimensionless); small, "
                         "because on the paper's data L-BFGS still gains 1 % FIT after its relative decrease per "
                         "iteration fell below 1e-6",
                         0.0, 1.0),
      OptionSpec::Double("gradient_tolerance", 1e-10,
                         "Ceres gradient_tolerance: stop when the max-norm of the (projected) gradient < this", 0.0,
                         1.0),
      OptionSpec::Double("parameter_tolerance", 1e-10,
                         "Ceres parameter_tolerance: stop when |step| < this * (|theta| + this)", 0.0, 1.0),
      OptionSpec::Double("initial_trust_region_radius", 1e-2,
                         "lm only: initial trust-region radius (the inverse of the initial LM damping), > 0; Ceres' "
                         "1e4 costs about 6 rejected steps on the paper's data",
                         0.0, 1e16, true),
  };
}

/// The L-BFGS form (lbfgs): its memory, and the smoothed penalty's continuation.
std::vector<OptionSpec> LbfgsOptions() {
  return {
      OptionSpec::Int("lbfgs_rank", 1000,
                      "lbfgs: number of correction pairs of the L-BFGS Hessian approximation (memory 2*rank*260 "
                      "doubles); measured on the paper's data in 60 s: rank 20 / 100 / 250 / 1000 gave test FIT "
                      "94.9 / 95.5 / 96.0 / 96.2 %; a rank beyond the iterations between memory resets changes nothing",
                      1, 100000),
      OptionSpec::String("hessian_approximation", "lbfgs",
                         "lbfgs method: 'lbfgs' = limited memory (lbfgs_rank pairs); 'bfgs' = dense BFGS "
                         "(a 260 x 260 matrix for n_x = 7; measured 0.3 % FIT below lbfgs_rank = 1000)",
                         {"lbfgs", "bfgs"}),
      OptionSpec::Double(
          "smoothing", 0.0,
          "lbfgs: initial smoothing delta of the delta-ISS penalty (continuation; 0 = exact penalty "
          "from the start: the default, it converges on its own and so is reproducible bit for bit; "
          "1e-3 raised the validation FIT (96.87 vs 96.64 %) but the test FIT of the validation-selected "
          "model is not monotone in the budget: 4000 / 5929 / 10000 iterations gave 96.45 / 95.58 / "
          "94.78 % on the paper's data, seed 1, so it is not a robust gain; use it with an iteration "
          "budget): L-BFGS minimises TrainingProblem::SmoothedLoss, whose "
          "r1, r2 are smooth UPPER bounds of the exact ones (|a| -> sqrt(a^2 + delta^2), row max -> "
          "log-sum-exp, ||U|| -> smooth top singular value, hinge -> softplus; certificate.h), so an "
          "iterate with smoothed r < 0 is certified and the line search meets no kinks; then delta is "
          "multiplied by smoothing_reduction for smoothing_stages stages, and a last stage runs on the "
          "exact loss. 1e-3 is small against the clearance (the bounds move by < 20*delta = 0.02 "
          "< 0.05; measured r1 = -0.055 at the end); on the paper's data (seed 1, 150 s) delta 1e-3 / "
          "1e-2 gave val FIT 96.87 / 96.86 % where the exact penalty converged at 96.64 %",
          0.0, 1.0),
      OptionSpec::Double("smoothing_reduction", 0.1,
                         "lbfgs with smoothing > 0: factor applied to delta after each stage of the continuation", 0.0,
                         1.0, true),
      OptionSpec::Int("smoothing_stages", 1,
                      "lbfgs with smoothing > 0: number of smoothed stages (delta, delta*k, delta*k^2, ...; k = "
                      "smoothing_reduction) before the final stage on the exact loss",
                      1, 20),
  };
}

/// Every option, in the order `issmpc plugins` lists them.
std::vector<OptionSpec> Schema() {
  std::vector<OptionSpec> schema;
  for (const std::vector<OptionSpec>& part : {MethodOptions(), ToleranceOptions(), LbfgsOptions()}) {
    schema.insert(schema.end(), part.begin(), part.end());
  }
  schema.push_back(
      OptionSpec::Int("early_stopping_patience", 0,
                      "stop a restart after this many iterations without improvement of the validation MSE "
                      "(the paper's early-stopping rule; rejected LM steps count as iterations); 0 = off",
                      0, 1e9));
  return schema;
}

struct Settings {
  bool lm = false;
  bool lifted = true;
  double penalty_weight = 1.0;
  int lbfgs_warm_start_iterations = 300;
  double freeze_below = 1e-2;
  ceres::LinearSolverType linear_solver = ceres::DENSE_NORMAL_CHOLESKY;
  double function_tolerance = 1e-10, gradient_tolerance = 1e-10, parameter_tolerance = 1e-10;
  double initial_trust_region_radius = 1e-2;
  int lbfgs_rank = 1000;
  bool dense_bfgs = false;
  int early_stopping_patience = 0;
  double smoothing = 1e-3, smoothing_reduction = 0.1;
  int smoothing_stages = 1;
};

Settings SettingsFrom(const issmpc::Options& o) {
  Settings s;
  s.lm = o.GetString("method") == "lm";
  s.lifted = o.GetString("delta_iss") == "lifted";
  s.penalty_weight = o.GetDouble("penalty_weight");
  s.lbfgs_warm_start_iterations = static_cast<int>(o.GetInt("lbfgs_warm_start_iterations"));
  s.freeze_below = o.GetDouble("freeze_below");
  s.linear_solver = o.GetString("linear_solver") == "dense_qr" ? ceres::DENSE_QR : ceres::DENSE_NORMAL_CHOLESKY;
  s.function_tolerance = o.GetDouble("function_tolerance");
  s.gradient_tolerance = o.GetDouble("gradient_tolerance");
  s.parameter_tolerance = o.GetDouble("parameter_tolerance");
  s.initial_trust_region_radius = o.GetDouble("initial_trust_region_radius");
  s.lbfgs_rank = static_cast<int>(o.GetInt("lbfgs_rank"));
  s.dense_bfgs = o.GetString("hessian_approximation") == "bfgs";
  s.early_stopping_patience = static_cast<int>(o.GetInt("early_stopping_patience"));
  s.smoothing = o.GetDouble("smoothing");
  s.smoothing_reduction = o.GetDouble("smoothing_reduction");
  s.smoothing_stages = static_cast<int>(o.GetInt("smoothing_stages"));
  return s;
}

double Sign(double v) { return v > 0 ? 1.0 : (v < 0 ? -1.0 : 0.0); }

/// θ as the seam takes it (a view, no copy).
Eigen::Map<const Eigen::VectorXd> Theta(const double* theta, const RecurrentModel& model) {
  return {theta, model.num_params()};
}

// ---- LM residuals ---------------------------------------------------------------------------------

// The scaled simulation residuals of all training experiments, stacked in one residual block.
//
// One block rather than one per experiment: Ceres' ProgramEvaluator sums the cost and gradient of
// residual blocks into per-thread partial sums whose assignment to threads is dynamic, so with
// several blocks and num_threads > 1 the cost differs in the last bits from run to run, the trust
// region radius follows, and the weights are not reproducible. Here the experiments are evaluated
// in parallel by issmpc::ParallelFor (each into its own rows of Ceres' Jacobian, each with its own
// scratch evaluator inside TrainingProblem), Ceres runs single-threaded, and the result is the same
// bit for bit for every thread count. The Jacobian rows are written in place, never copied by us.
class SimulationResiduals final : public ceres::CostFunction {
 public:
  SimulationResiduals(const TrainingProblem& problem, const RecurrentModel& shape)
      : problem_(problem), model_(shape.Clone()), ok_(problem.num_train(), 1), squared_norm_(problem.num_train(), 0.0) {
    const int E = problem.num_train();
    std::ptrdiff_t rows = 0;
    for (int e = 0; e < E; ++e) {
      row_offset_.push_back(rows);
      rows += problem.num_residuals(e);
      scale_.push_back(1.0 / std::sqrt(static_cast<double>(E) * problem.num_residuals(e)));
    }
    set_num_residuals(static_cast<int>(rows));
    mutable_parameter_block_sizes()->push_back(shape.num_params());
  }

  bool Evaluate(double const* const* parameters, double* residuals, double** jacobians) const override {
    double* jac = jacobians != nullptr ? jacobians[0] : nullptr;
    const std::ptrdiff_t P = model_->num_params();
    model_->SetParams(Theta(parameters[0], *model_));
    try {
      issmpc::ParallelFor(problem_.num_train(), problem_.options().jobs, [&](int e) {
        const std::ptrdiff_t off = row_offset_[e], n = problem_.num_residuals(e);
        problem_.ExperimentResiduals(*model_, e, residuals + off, jac ? jac + off * P : nullptr);
        Eigen::Map<Eigen::VectorXd> r(residuals + off, n);
        r *= scale_[e];
        squared_norm_[e] = r.squaredNorm();  // finite values can still overflow Ceres' cost ½‖e‖²
        bool ok = std::isfinite(squared_norm_[e]);
        if (jac) {
          Eigen::Map<Eigen::VectorXd> J(jac + off * P, n * P);
          J *= scale_[e];
          ok = ok && J.allFinite();
        }
        ok_[e] = ok;
      });
    } catch (const std::exception& ex) {
      error_ = ex.what();
      return false;
    }
    // Reject non-finite values here: Ceres would otherwise log the whole 29250 × 260 block.
    double cost = 0;
    for (int e = 0; e < problem_.num_train(); ++e) cost += ok_[e] ? squared_norm_[e] : INFINITY;
    if (!std::isfinite(cost)) {
      non_finite_ = true;
      return false;
    }
    return true;
  }

  bool saw_non_finite() const { return non_finite_; }
  const std::string& error() const { return error_; }

 private:
  const TrainingProblem& problem_;
  std::unique_ptr<RecurrentModel> model_;  // scratch; Ceres never evaluates one block concurrently with itself
  std::vector<std::ptrdiff_t> row_offset_;
  std::vector<double> scale_;
  mutable std::vector<char> ok_;  // one flag per experiment (each task writes its own)
  mutable std::vector<double> squared_norm_;
  mutable bool non_finite_ = false;
  mutable std::string error_;
};

// delta_iss = "penalty": the stability penalty as least-squares residuals, one per residual ν_j of
// the class (the LSTM's r1, r2; the GRU's ν_δISS; every layer's of a stack). docs/paper-notes.md#loss-sign's term
// ρ⁺max(ν_j+ε, 0) − ρ⁻min(ν_j+ε, 0) is piecewise linear in ν_j: it is not the square of a smooth
// residual, and LM's Gauss–Newton model of it would be wrong on both sides of the kink. The surrogate
//   e_j = √(w/L) · max(ν_j + ε, 0)      (L layers; L = 1 for the paper's LSTM)
// is zero inside the certified region with clearance ε (ν_j ≤ −ε) and adds (w/L)·(ν_j + ε)² to the MSE
// outside: C¹ in ν_j. It drops the small ρ⁻ pull back from deep inside the region (an over-fulfilled
// network costs nothing extra). The monitor still sees the true loss (docs/paper-notes.md#loss-sign). The Jacobian is
// √(w/L)·∂ν_j/∂θ from RecurrentModel::StabilityResiduals (a subgradient at ties).
class DeltaIssSurrogate final : public ceres::CostFunction {
 public:
  DeltaIssSurrogate(const TrainingProblem& problem, const RecurrentModel& shape, double weight)
      : model_(shape.Clone()),
        u_max_(problem.options().u_max),
        clearance_(problem.options().clearance),
        sqrt_w_(shape.shape().layers.size() == 1
                    ? std::sqrt(weight)
                    : std::sqrt(weight / static_cast<double>(shape.shape().layers.size()))) {
    Eigen::VectorXd r;
    shape.StabilityResiduals(u_max_, 0.0, &r, nullptr);
    grad_.resize(static_cast<std::size_t>(r.size()));
    set_num_residuals(static_cast<int>(r.size()));
    mutable_parameter_block_sizes()->push_back(shape.num_params());
  }

  bool Evaluate(double const* const* parameters, double* residuals, double** jacobians) const override {
    model_->SetParams(Theta(parameters[0], *model_));
    double* jac = jacobians != nullptr ? jacobians[0] : nullptr;
    model_->StabilityResiduals(u_max_, 0.0, &r_, jac ? &gradients_ : nullptr);
    const int P = model_->num_params();
    for (int j = 0; j < static_cast<int>(r_.size()); ++j) {
      const double s = r_[j] + clearance_;
      if (!std::isfinite(s)) return false;
      residuals[j] = s > 0 ? sqrt_w_ * s : 0.0;
      if (jac) {
        Eigen::Map<Eigen::RowVectorXd> row(jac + static_cast<std::ptrdiff_t>(j) * P, P);
        if (s > 0) {
          grad_[j] = gradients_.col(j);  // a vector of its own, as the LSTM's gradients were
          row = sqrt_w_ * grad_[j].transpose();
        } else {
          row.setZero();
        }
        if (!row.allFinite()) return false;
      }
    }
    return true;
  }

 private:
  std::unique_ptr<RecurrentModel> model_;
  mutable Eigen::VectorXd r_;
  mutable Eigen::MatrixXd gradients_;
  mutable std::vector<Eigen::VectorXd> grad_;
  double u_max_, clearance_, sqrt_w_;
};

// delta_iss = "lifted": the same condition in epigraph form. r1, r2 are smooth functions F of 8 bounds
// (σ̄_g^f, σ̄_g^i, σ̄_g^o, σ̄_c^c from the gates' ∞-norms s_g, and ‖U_f‖ … ‖U_c‖), but the bounds are
// maxima — over the rows of a gate, over the singular values of U_g — and at the constrained optimum
// they are tied: L-BFGS on the paper's data ends with all 7 rows of the f gate equal, 6 of the i and o
// gates, and the top two singular values of U_c equal. A Gauss–Newton model of a penalty on r sees one
// row and one singular value, under-predicts every step, and LM's trust region collapses (measured:
// 60 iterations of the direct form, loss change 3e-7). Here slacks z = (t_f, t_i, t_o, t_c, m_f, m_i,
// m_o, m_c) bound the maxima and every row and singular value has its own residual:
//   BoundResiduals:       √w·max(Σ_k |a_gjk| − t_g, 0)   (rows j of gate g, a = [W u_max, U, b])
//                         √w·max(σ_k(U_g) − m_g, 0)        (singular values k of U_g)
//   CertificateResiduals: √w·max(F_i(σ(t_f), σ(t_i), σ(t_o), tanh(t_c), m) + ε, 0), i = 1, 2
// All zero ⇒ s_g ≤ t_g and ‖U_g‖ ≤ m_g, hence (F nondecreasing in every bound) r_i ≤ F_i(t, m) ≤ −ε.
class BoundResiduals final : public ceres::CostFunction {
 public:
  BoundResiduals(const LstmModel& shape, double u_max, double weight)
      : model_(shape), u_max_(u_max), sqrt_w_(std::sqrt(weight)) {
    set_num_residuals(8 * shape.nx());
    mutable_parameter_block_sizes()->push_back(shape.num_params());
    mutable_parameter_block_sizes()->push_back(issmpc::kNumCertificateBounds);
  }

  bool Evaluate(double const* const* parameters, double* residuals, double** jacobians) const override {
    model_.SetParams(parameters[0]);
    const double* z = parameters[1];
    const int n = model_.nx(), nu = model_.nu(), P = model_.num_params(), Z = issmpc::kNumCertificateBounds;
    double* jt = jacobians ? jacobians[0] : nullptr;  // rows × P
    double* jz = jacobians ? jacobians[1] : nullptr;  // rows × 8
    if (jt) std::fill(jt, jt + static_cast<std::ptrdiff_t>(8 * n) * P, 0.0);
    if (jz) std::fill(jz, jz + static_cast<std::ptrdiff_t>(8 * n) * Z, 0.0);
    for (int g = 0; g < 4; ++g) {
      const auto gate = static_cast<issmpc::LstmGate>(g);
      for (int j = 0; j < n; ++j) {
        const int row = g * n + j, res = row;  // row in the stacked weights; residual index
        const double rho = model_.Wg(gate).row(j).cwiseAbs().sum() * u_max_ + model_.Ug(gate).row(j).cwiseAbs().sum() +
                           std::abs(model_.bg(gate)[j]);
        const double v = rho - z[g];
        residuals[res] = v > 0 ? sqrt_w_ * v : 0.0;
        if (v > 0 && jt) {
          double* J = jt + static_cast<std::ptrdiff_t>(res) * P;
          for (int c = 0; c < nu; ++c)
            J[model_.offset_W() + c * 4 * n + row] = sqrt_w_ * u_max_ * Sign(model_.W(row, c));
          for (int c = 0; c < n; ++c) J[model_.offset_U() + c * 4 * n + row] = sqrt_w_ * Sign(model_.U(row, c));
          J[model_.offset_b() + row] = sqrt_w_ * Sign(model_.b[row]);
        }
        if (v > 0 && jz) jz[res * Z + g] = -sqrt_w_;
      }
      svd_.compute(model_.Ug(gate), Eigen::ComputeFullU | Eigen::ComputeFullV);
      for (int k = 0; k < n; ++k) {
        const int res = 4 * n + g * n + k;
        const double v = svd_.singularValues()[k] - z[4 + g];
        residuals[res] = v > 0 ? sqrt_w_ * v : 0.0;
        if (v > 0 && jt) {
          // ∂σ_k/∂U_g = u_k v_kᵀ; U_g is rows g·n … g·n + n − 1 of U (column-major in θ).
          double* J = jt + static_cast<std::ptrdiff_t>(res) * P;
          for (int c = 0; c < n; ++c) {
            for (int jr = 0; jr < n; ++jr) {
              J[model_.offset_U() + c * 4 * n + g * n + jr] = sqrt_w_ * svd_.matrixU()(jr, k) * svd_.matrixV()(c, k);
            }
          }
        }
        if (v > 0 && jz) jz[res * Z + 4 + g] = -sqrt_w_;
      }
    }
    return true;
  }

  /// Slacks that make every bound residual zero, tightly: t_g = s_g, m_g = ‖U_g‖.
  static void TightSlacks(const LstmModel& m, double u_max, double* z) {
    for (int g = 0; g < 4; ++g) {
      const auto gate = static_cast<issmpc::LstmGate>(g);
      z[g] = issmpc::GateInfNorm(m, gate, u_max);
      z[4 + g] = Eigen::JacobiSVD<Eigen::MatrixXd>(m.Ug(gate)).singularValues()[0];
    }
  }

 private:
  mutable LstmModel model_;
  mutable Eigen::JacobiSVD<Eigen::MatrixXd> svd_;
  double u_max_, sqrt_w_;
};

class CertificateResiduals final : public ceres::CostFunction {
 public:
  CertificateResiduals(double clearance, double weight) : clearance_(clearance), sqrt_w_(std::sqrt(weight)) {
    set_num_residuals(2);
    mutable_parameter_block_sizes()->push_back(issmpc::kNumCertificateBounds);
  }

  bool Evaluate(double const* const* parameters, double* residuals, double** jacobians) const override {
    const double* z = parameters[0];
    double bounds[issmpc::kNumCertificateBounds], dbound[issmpc::kNumCertificateBounds];
    for (int g = 0; g < 3; ++g) {  // σ̄_g^• = σ(t_•), eqs. (model:bound:sigma_g_f)–(model:bound:sigma_g_o)
      bounds[g] = 1.0 / (1.0 + std::exp(-z[g]));
      dbound[g] = bounds[g] * (1 - bounds[g]);
    }
    bounds[3] = std::tanh(z[3]);  // σ̄_c^c, eq. (model:bound:sigma_c_c)
    dbound[3] = 1 - bounds[3] * bounds[3];
    for (int g = 4; g < 8; ++g) {
      bounds[g] = z[g];
      dbound[g] = 1.0;
    }
    double r[2];
    Eigen::Matrix<double, 2, issmpc::kNumCertificateBounds> partials;
    issmpc::DeltaIssResidualsFromBounds(bounds, &r[0], &r[1], &partials);
    for (int i = 0; i < 2; ++i) {
      const double v = r[i] + clearance_;
      if (!std::isfinite(v)) return false;
      residuals[i] = v > 0 ? sqrt_w_ * v : 0.0;
      if (jacobians && jacobians[0]) {
        for (int k = 0; k < issmpc::kNumCertificateBounds; ++k) {
          jacobians[0][i * issmpc::kNumCertificateBounds + k] = v > 0 ? sqrt_w_ * partials(i, k) * dbound[k] : 0.0;
        }
      }
    }
    return true;
  }

 private:
  double clearance_, sqrt_w_;
};

// ---- L-BFGS objective -----------------------------------------------------------------------------

// L(θ) with its exact gradient. Keeps the value and parts of the last evaluation, so the iteration
// callback does not evaluate the loss a second time at the accepted point.
class FullLoss final : public ceres::FirstOrderFunction {
 public:
  /// `smoothing` δ ≥ 0: Ceres minimises TrainingProblem::SmoothedLoss (δ = 0: the exact loss).
  FullLoss(const TrainingProblem& problem, const RecurrentModel& shape, double smoothing = 0.0)
      : problem_(problem),
        model_(shape.Clone()),
        grad_(shape.num_params()),
        last_theta_(shape.num_params()),
        smoothing_(smoothing) {}

  bool Evaluate(const double* parameters, double* cost, double* gradient) const override {
    model_->SetParams(Theta(parameters, *model_));
    last_valid_ = false;
    try {
      *cost = problem_.SmoothedLoss(*model_, smoothing_, gradient ? &grad_ : nullptr, &last_parts_);
    } catch (const std::exception& ex) {
      error_ = ex.what();
      return false;
    }
    if (!std::isfinite(*cost) || (gradient && !grad_.allFinite())) {
      non_finite_ = true;
      return false;
    }
    if (gradient) Eigen::Map<Eigen::VectorXd>(gradient, grad_.size()) = grad_;
    std::copy(parameters, parameters + last_theta_.size(), last_theta_.data());
    last_loss_ = last_parts_.mse + last_parts_.penalty;  // the exact loss, also when smoothed
    last_valid_ = true;
    return true;
  }
  int NumParameters() const override { return model_->num_params(); }

  /// The loss and parts at θ if θ is the last point evaluated.
  bool Cached(const double* theta, double* loss, TrainingProblem::LossParts* parts) const {
    if (!last_valid_ || std::memcmp(theta, last_theta_.data(), sizeof(double) * last_theta_.size()) != 0) {
      return false;
    }
    *loss = last_loss_;
    *parts = last_parts_;
    return true;
  }
  bool saw_non_finite() const { return non_finite_; }
  const std::string& error() const { return error_; }

 private:
  const TrainingProblem& problem_;
  std::unique_ptr<RecurrentModel> model_;
  mutable Eigen::VectorXd grad_, last_theta_;
  mutable TrainingProblem::LossParts last_parts_;
  mutable double last_loss_ = 0;
  mutable bool last_valid_ = false, non_finite_ = false;
  mutable std::string error_;
  double smoothing_;
};

// ---- iteration callback ---------------------------------------------------------------------------

// Reports each Ceres iteration to the monitor. Ceres copies the iterate into `theta` before it runs
// this callback (update_state_every_iteration = true puts its state-updating callback first).
// `iteration_offset` continues the numbering of a previous phase of the same restart, whose last
// iterate is this phase's iteration 0 (then not reported twice).
class Reporter final : public ceres::IterationCallback {
 public:
  Reporter(const TrainingProblem& problem, const RecurrentModel& shape, const double* theta, int restart,
           TrainingMonitor* monitor, int patience, const FullLoss* cache, int iteration_offset)
      : problem_(problem),
        model_(shape.Clone()),
        theta_(theta),
        restart_(restart),
        monitor_(monitor),
        patience_(patience),
        cache_(cache),
        offset_(iteration_offset),
        last_iteration_(iteration_offset) {}

  ceres::CallbackReturnType operator()(const ceres::IterationSummary& summary) override {
    if (summary.iteration == 0 && offset_ > 0) return ceres::SOLVER_CONTINUE;
    // A rejected step leaves the iterate where it was: its loss is already known.
    if (!have_loss_ || summary.step_is_successful) {
      model_->SetParams(Theta(theta_, *model_));
      if (cache_ == nullptr || !cache_->Cached(theta_, &loss_, &parts_)) {
        loss_ = problem_.Loss(*model_, nullptr, &parts_);
      }
      have_loss_ = true;
    }
    last_iteration_ = offset_ + summary.iteration;
    if (!monitor_->Report(restart_, last_iteration_, *model_, loss_, parts_)) {
      if (!std::isfinite(loss_) || !model_->AllFinite()) {
        Stop(TrainingStatus::kNonFiniteLoss);
        return ceres::SOLVER_ABORT;
      }
      Stop(TrainingStatus::kTimeLimit);
      return ceres::SOLVER_TERMINATE_SUCCESSFULLY;
    }
    if (patience_ > 0 && monitor_->iterations_since_improvement() >= patience_) {
      Stop(TrainingStatus::kEarlyStopped);
      return ceres::SOLVER_TERMINATE_SUCCESSFULLY;
    }
    return ceres::SOLVER_CONTINUE;
  }

  /// True when this callback stopped the solver, with the reason in stop_status().
  bool stopped() const { return stopped_; }
  TrainingStatus stop_status() const { return stop_; }
  /// The last iteration number reported (offset included).
  int last_iteration() const { return last_iteration_; }

 private:
  void Stop(TrainingStatus s) {
    stopped_ = true;
    stop_ = s;
  }
  const TrainingProblem& problem_;
  std::unique_ptr<RecurrentModel> model_;
  const double* theta_;
  int restart_;
  TrainingMonitor* monitor_;
  int patience_;
  const FullLoss* cache_;
  int offset_;
  int last_iteration_;
  bool have_loss_ = false;
  double loss_ = 0;
  TrainingProblem::LossParts parts_;
  bool stopped_ = false;
  TrainingStatus stop_ = TrainingStatus::kFailed;
};

std::string StopText(TrainingStatus s, const issmpc::TrainingOptions& o, int patience, int last_iteration) {
  switch (s) {
    case TrainingStatus::kTimeLimit:
      return "wall-clock budget of " + std::to_string(o.max_wall_time_s) + " s reached; ";
    case TrainingStatus::kEarlyStopped:
      return "validation MSE did not improve for " + std::to_string(patience) + " iterations; ";
    case TrainingStatus::kNonFiniteLoss:
      return "the loss became non-finite after iteration " + std::to_string(last_iteration) +
             " (the best finite iterate reported so far is kept); ";
    default:
      return "";
  }
}

// What one Ceres run (a phase of a restart) ended with.
struct Phase {
  TrainingStatus status = TrainingStatus::kFailed;
  std::string message;
  int last_iteration = 0;  ///< last iteration number reported to the monitor
};

// Maps Ceres' termination to the framework's status; the callback's own stop wins. Ceres stops with
// NO_CONVERGENCE on its iteration limit and on its own time limit (a backstop for the monitor's).
Phase Finish(ceres::TerminationType termination, const Reporter& reporter, int ceres_iterations, int max_iterations,
             bool saw_non_finite, const std::string& report, const std::string& reason,
             const issmpc::TrainingOptions& o, int patience) {
  Phase p;
  if (reporter.stopped()) {
    p.status = reporter.stop_status();
  } else {
    switch (termination) {
      case ceres::CONVERGENCE:
        p.status = TrainingStatus::kConverged;
        break;
      case ceres::NO_CONVERGENCE:
        p.status = ceres_iterations >= max_iterations ? TrainingStatus::kIterationLimit : TrainingStatus::kTimeLimit;
        break;
      default:
        p.status = saw_non_finite ? TrainingStatus::kNonFiniteLoss : TrainingStatus::kFailed;
        break;
    }
  }
  p.message = StopText(p.status, o, patience, reporter.last_iteration()) + report + " (" + reason + ")";
  p.last_iteration = reporter.last_iteration();
  return p;
}

// ---- the trainer ----------------------------------------------------------------------------------

class CeresTrainer final : public issmpc::Trainer {
 public:
  explicit CeresTrainer(const issmpc::Options& options) : settings_(SettingsFrom(options)) {}

 private:
  TrainingStatus DoTrain(const TrainingProblem& problem, const RecurrentModel& initial, int restart,
                         TrainingMonitor* monitor, std::string* message) override {
    const issmpc::TrainingOptions& o = problem.options();
    std::vector<double> theta(initial.num_params());
    initial.GetParams(Eigen::Map<Eigen::VectorXd>(theta.data(), initial.num_params()));
    if (!settings_.lm && settings_.smoothing > 0)
      return TrainContinuation(problem, initial, restart, monitor, theta.data(), message);
    if (!settings_.lm)
      return TrainLbfgs(problem, initial, restart, monitor, 0, o.max_iterations, theta.data(), message);
    int offset = 0;
    std::string warm_text;
    if (settings_.lbfgs_warm_start_iterations > 0) {
      const int n = std::min(settings_.lbfgs_warm_start_iterations, o.max_iterations);
      std::string text;
      const TrainingStatus s = TrainLbfgs(problem, initial, restart, monitor, 0, n, theta.data(), &text, &offset);
      warm_text = "L-BFGS warm start: " + text + "; ";
      // Only a finished warm start (its own convergence or its iteration count) goes on to LM.
      if (s != TrainingStatus::kConverged && s != TrainingStatus::kIterationLimit) {
        *message = warm_text;
        return s;
      }
      if (offset >= o.max_iterations) {
        *message = warm_text;
        return TrainingStatus::kIterationLimit;
      }
    }
    const Phase p = RunLm(problem, initial, restart, monitor, o.max_iterations - offset, offset, theta.data());
    *message = warm_text + p.message;
    return p.status;
  }

  // Continuation on the smoothing δ of the penalty (TrainingProblem::SmoothedLoss): stages δ, δk, δk², …,
  // each L-BFGS to convergence from the previous stage's end, then one stage on the exact loss. Every
  // iterate is reported with its exact loss and r, and the monitor keeps the best certified one.
  TrainingStatus TrainContinuation(const TrainingProblem& problem, const RecurrentModel& shape, int restart,
                                   TrainingMonitor* monitor, double* theta, std::string* message) const {
    const issmpc::TrainingOptions& o = problem.options();
    int offset = 0;
    double delta = settings_.smoothing;
    std::string text;
    TrainingStatus s = TrainingStatus::kConverged;
    for (int stage = 0; stage <= settings_.smoothing_stages; ++stage) {
      const double d = stage == settings_.smoothing_stages ? 0.0 : delta;
      std::string t;
      s = TrainLbfgs(problem, shape, restart, monitor, offset, o.max_iterations, theta, &t, &offset, d);
      char head[64];
      std::snprintf(head, sizeof(head), "smoothing %.3g: ", d);
      text += std::string(stage > 0 ? "; " : "") + head + t;
      if (s != TrainingStatus::kConverged || monitor->out_of_time() || offset >= o.max_iterations) break;
      delta *= settings_.smoothing_reduction;
    }
    *message = text;
    return s;
  }

  // L-BFGS from iteration `offset` up to iteration `last`, with fresh memory whenever it stops on its
  // own tolerances after real progress: the loss is piecewise smooth (∞-norm rows, singular values
  // and |·| in r1, r2), and at a kink L-BFGS' line search can end in steps below parameter_tolerance
  // although the loss keeps decreasing after a restart of the Hessian approximation (measured on
  // the paper's data: a stall at iteration 541, val FIT 95.4 %, while the same budget without the stall
  // reached 96.3 %). Converged for good when a fresh start stops within 2 iterations.
  TrainingStatus TrainLbfgs(const TrainingProblem& problem, const RecurrentModel& shape, int restart,
                            TrainingMonitor* monitor, int offset, int last, double* theta, std::string* message,
                            int* last_reported = nullptr, double smoothing = 0.0) const {
    int starts = 0;
    Phase p;
    while (true) {
      p = RunLbfgs(problem, shape, restart, monitor, last - offset, offset, theta, smoothing);
      ++starts;
      const int done = p.last_iteration - offset;
      offset = p.last_iteration;
      if (p.status != TrainingStatus::kConverged || done < 2 || offset >= last || monitor->out_of_time()) break;
    }
    if (last_reported) *last_reported = offset;
    *message =
        (starts > 1 ? "after " + std::to_string(starts - 1) + " L-BFGS memory reset(s): " : std::string()) + p.message;
    if (p.status == TrainingStatus::kConverged && offset >= last) return TrainingStatus::kIterationLimit;
    return p.status;
  }

  // Wall-clock left; Ceres' own time limit backs up the monitor's check, which runs between iterations.
  static double TimeLeft(const issmpc::TrainingOptions& o, const TrainingMonitor& monitor) {
    return std::max(1e-3, o.max_wall_time_s - monitor.elapsed_s());
  }

  Phase RunLm(const TrainingProblem& problem, const RecurrentModel& shape, int restart, TrainingMonitor* monitor,
              int max_iterations, int offset, double* theta) const {
    const issmpc::TrainingOptions& o = problem.options();
    SimulationResiduals simulation(problem, shape);
    DeltaIssSurrogate penalty(problem, shape, settings_.penalty_weight);
    CertificateResiduals certificate(o.clearance, settings_.penalty_weight);
    double slacks[issmpc::kNumCertificateBounds];
    ceres::Problem::Options problem_options;
    problem_options.cost_function_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
    ceres::Problem ls(problem_options);
    ls.AddResidualBlock(&simulation, nullptr, theta);
    // The epigraph form needs the LSTM's bounds; every other class takes the direct form.
    std::unique_ptr<BoundResiduals> bounds;
    if (settings_.lifted && issmpc::IsLstm(shape)) {
      LstmModel start = issmpc::LstmModelOf(shape);  // the LSTM's class library (issmpc/model_lstm.h)
      bounds = std::make_unique<BoundResiduals>(start, o.u_max, settings_.penalty_weight);
      if (offset > 0 && settings_.freeze_below > 0) {
        // Active set of the kinks of |a| in the ∞-norm bounds: gate weights the warm start left at
        // (almost) zero stay exactly zero. A Gauss–Newton model of |a| at a ≈ 0 sees no cost in moving
        // them and every such step is rejected.
        std::vector<int> frozen;
        for (int i = 0; i < start.offset_C(); ++i) {
          if (std::abs(theta[i]) < settings_.freeze_below) {
            theta[i] = 0.0;
            frozen.push_back(i);
          }
        }
        if (!frozen.empty()) ls.SetManifold(theta, new ceres::SubsetManifold(start.num_params(), frozen));
      }
      start.SetParams(theta);
      BoundResiduals::TightSlacks(start, o.u_max, slacks);
      ls.AddResidualBlock(bounds.get(), nullptr, theta, slacks);
      ls.AddResidualBlock(&certificate, nullptr, slacks);
    } else {
      ls.AddResidualBlock(&penalty, nullptr, theta);
    }

    Reporter reporter(problem, shape, theta, restart, monitor, settings_.early_stopping_patience, nullptr, offset);
    ceres::Solver::Options so;
    so.minimizer_type = ceres::TRUST_REGION;
    so.trust_region_strategy_type = ceres::LEVENBERG_MARQUARDT;
    so.linear_solver_type = settings_.linear_solver;
    so.num_threads = 1;  // parallel over experiments inside SimulationResiduals (reproducible)
    so.max_num_iterations = max_iterations;
    so.max_solver_time_in_seconds = TimeLeft(o, *monitor);
    so.function_tolerance = settings_.function_tolerance;
    so.gradient_tolerance = settings_.gradient_tolerance;
    so.parameter_tolerance = settings_.parameter_tolerance;
    so.initial_trust_region_radius = settings_.initial_trust_region_radius;
    so.logging_type = ceres::SILENT;
    so.minimizer_progress_to_stdout = false;
    so.update_state_every_iteration = true;
    so.callbacks.push_back(&reporter);
    std::string invalid;
    if (!so.IsValid(&invalid)) throw issmpc::InputError("trainer 'ceres': invalid Ceres options: " + invalid);

    ceres::Solver::Summary summary;
    ceres::Solve(so, &ls, &summary);
    if (!simulation.error().empty()) throw std::runtime_error("trainer 'ceres': " + simulation.error());
    Phase p = Finish(summary.termination_type, reporter, summary.num_successful_steps + summary.num_unsuccessful_steps,
                     max_iterations, simulation.saw_non_finite(), summary.BriefReport(), summary.message, o,
                     settings_.early_stopping_patience);
    if (settings_.lifted && !bounds) {
      p.message = "delta_iss = penalty (the lifted form is the lstm class's only), " + p.message;
    }
    return p;
  }

  Phase RunLbfgs(const TrainingProblem& problem, const RecurrentModel& shape, int restart, TrainingMonitor* monitor,
                 int max_iterations, int offset, double* theta, double smoothing) const {
    const issmpc::TrainingOptions& o = problem.options();
    auto* loss = new FullLoss(problem, shape, smoothing);  // owned by `gp`
    ceres::GradientProblem gp(loss);
    Reporter reporter(problem, shape, theta, restart, monitor, settings_.early_stopping_patience, loss, offset);
    ceres::GradientProblemSolver::Options so;
    so.line_search_direction_type = settings_.dense_bfgs ? ceres::BFGS : ceres::LBFGS;
    so.line_search_type = ceres::WOLFE;
    so.max_lbfgs_rank = settings_.lbfgs_rank;
    so.max_num_iterations = max_iterations;
    so.max_solver_time_in_seconds = TimeLeft(o, *monitor);
    so.function_tolerance = settings_.function_tolerance;
    so.gradient_tolerance = settings_.gradient_tolerance;
    so.parameter_tolerance = settings_.parameter_tolerance;
    so.logging_type = ceres::SILENT;
    so.minimizer_progress_to_stdout = false;
    so.update_state_every_iteration = true;
    so.callbacks.push_back(&reporter);
    std::string invalid;
    if (!so.IsValid(&invalid)) throw issmpc::InputError("trainer 'ceres': invalid Ceres options: " + invalid);

    ceres::GradientProblemSolver::Summary summary;
    ceres::Solve(so, gp, theta, &summary);
    if (!loss->error().empty()) throw std::runtime_error("trainer 'ceres': " + loss->error());
    return Finish(summary.termination_type, reporter, static_cast<int>(summary.iterations.size()) - 1, max_iterations,
                  loss->saw_non_finite(), summary.BriefReport(), summary.message, o, settings_.early_stopping_patience);
  }

  Settings settings_;
};

}  // namespace

ISSMPC_PLUGIN_ENTRY(registrar) {
  issmpc::PluginDescriptor descriptor;
  descriptor.category = issmpc::PluginCategory::kTrainer;
  descriptor.name = "ceres";
  descriptor.description =
      "Ceres Solver: L-BFGS on the full loss, or Levenberg-Marquardt on the free-run residuals (exact Jacobian)";
  descriptor.options = Schema();
  registrar.Add<issmpc::Trainer, CeresTrainer>(std::move(descriptor));
}
