// mpc_solver/ceres: the MPC's NLP (mpc.h: f(U) = ‖r(U)‖² + c over u_min ≤ u ≤ u_max, the
// single-shooting form of eqs. (mpc:fist_mpc)–(mpc:costfunction)) is a bounded nonlinear least-squares
// problem, so it is handed to Ceres Solver's trust-region minimiser (Levenberg–Marquardt by
// default) with the input bounds as parameter bounds (Ceres projects its steps onto the box,
// Coleman–Li style). Ceres minimises ½‖r‖², which has the same minimiser as f; the objective of
// the result is re-evaluated from the NLP by MpcSolver::Solve.
//
// One residual block of num_residuals() rows on one parameter block of num_variables() entries,
// with the NLP's exact Jacobian (row-major, the layout Ceres expects); dense QR. The Problem is built
// once per size (and per pattern of fixed inputs, u_min = u_max, which are held by a
// SubsetManifold because Ceres refuses equal bounds) and reused, the bounds updated per solve.
// Nothing is printed: logging_type = SILENT, minimizer_progress_to_stdout = false.
#include <ceres/ceres.h>

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <limits>
#include <memory>
#include <string>
#include <vector>

#include "issmpc/error.h"
#include "issmpc/mpc.h"
#include "issmpc/options.h"
#include "issmpc/plugin.h"

namespace {

using issmpc::MpcNlp;
using issmpc::MpcSolveResult;
using issmpc::MpcSolveStatus;
using issmpc::OptionSpec;

/// r(U) with ∂r/∂U from the bound NLP. Returns false on a non-finite value, which makes Ceres
/// reject the step (or fail cleanly at the start) instead of continuing with NaN.
class ResidualFunction final : public ceres::CostFunction {
 public:
  ResidualFunction(int num_residuals, int num_variables) : n_(num_variables) {
    set_num_residuals(num_residuals);
    mutable_parameter_block_sizes()->push_back(num_variables);
  }
  void Bind(MpcNlp* nlp) { nlp_ = nlp; }

  bool Evaluate(double const* const* parameters, double* residuals, double** jacobians) const override {
    double* jacobian = jacobians != nullptr ? jacobians[0] : nullptr;
    nlp_->Residuals(parameters[0], residuals, jacobian);
    const int m = num_residuals();
    for (int k = 0; k < m; ++k) {
      if (!std::isfinite(residuals[k])) return false;
    }
    if (jacobian != nullptr) {
      for (int k = 0; k < m * n_; ++k) {
        if (!std::isfinite(jacobian[k])) return false;
      }
    }
    return true;
  }

 private:
  int n_;
  MpcNlp* nlp_ = nullptr;
};

std::vector<OptionSpec> Schema() {
  const double kInf = std::numeric_limits<double>::infinity();
  return {
      OptionSpec::String("trust_region_strategy", "levenberg_marquardt",
                         "Ceres' trust_region_strategy_type: levenberg_marquardt or dogleg (Powell's, "
                         "traditional); both keep the iterates within the input bounds",
                         {"levenberg_marquardt", "dogleg"}),
      OptionSpec::Double("initial_trust_region_radius", 1e4,
                         "Ceres' initial_trust_region_radius (for Levenberg-Marquardt the inverse of the initial "
                         "damping; Ceres' default 1e4 makes the first step nearly Gauss-Newton)",
                         0.0, kInf, true),
      OptionSpec::Bool("jacobi_scaling", true,
                       "Ceres' jacobi_scaling: scale the columns of the Jacobian (the inputs u(k+i)) to unit "
                       "norm before the linear solve"),
  };
}

class CeresMpcSolver final : public issmpc::MpcSolver {
 public:
  explicit CeresMpcSolver(const issmpc::Options& o) {
    const std::string& strategy = o.GetString("trust_region_strategy");
    if (strategy == "levenberg_marquardt") {
      options_.trust_region_strategy_type = ceres::LEVENBERG_MARQUARDT;
    } else if (strategy == "dogleg") {
      options_.trust_region_strategy_type = ceres::DOGLEG;
    } else {
      throw issmpc::InputError("mpc_solver ceres: trust_region_strategy '" + strategy +
                               "' is not one of levenberg_marquardt, dogleg");
    }
    options_.minimizer_type = ceres::TRUST_REGION;
    options_.linear_solver_type = ceres::DENSE_QR;
    options_.initial_trust_region_radius = o.GetDouble("initial_trust_region_radius");
    options_.max_trust_region_radius = std::max(options_.max_trust_region_radius, options_.initial_trust_region_radius);
    options_.jacobi_scaling = o.GetBool("jacobi_scaling");
    options_.num_threads = 1;  // the MPC is small; the closed loops run in parallel instead
    options_.logging_type = ceres::SILENT;
    options_.minimizer_progress_to_stdout = false;
  }

 private:
  /// Builds the Problem when the sizes or the set of fixed inputs changed since the last solve.
  void Prepare(const MpcNlp& nlp) {
    const int n = nlp.num_variables();
    const int m = nlp.num_residuals();
    const Eigen::VectorXd& lo = nlp.lower();
    const Eigen::VectorXd& hi = nlp.upper();
    bool same_fixed = problem_ != nullptr && n == n_ && m == m_;
    int count = 0;
    for (int i = 0; i < n; ++i) {
      if (lo[i] == hi[i]) {
        if (same_fixed && (count >= static_cast<int>(fixed_.size()) || fixed_[count] != i)) same_fixed = false;
        ++count;
      }
    }
    if (same_fixed && count == static_cast<int>(fixed_.size())) return;

    fixed_.clear();
    for (int i = 0; i < n; ++i) {
      if (lo[i] == hi[i]) fixed_.push_back(i);
    }
    n_ = n;
    m_ = m;
    problem_.reset();
    x_.assign(n, 0.0);  // the parameter block: Ceres keys it by address, so x_ is not resized below
    residual_ = std::make_unique<ResidualFunction>(m, n);
    ceres::Problem::Options po;
    po.cost_function_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
    problem_ = std::make_unique<ceres::Problem>(po);
    problem_->AddResidualBlock(residual_.get(), nullptr, x_.data());
    if (!fixed_.empty()) problem_->SetManifold(x_.data(), new ceres::SubsetManifold(n, fixed_));
  }

  void DoSolve(MpcNlp& nlp, const issmpc::MpcSolverBudget& budget, MpcSolveResult* result) override {
    const int n = nlp.num_variables();
    const Eigen::VectorXd& lo = nlp.lower();
    const Eigen::VectorXd& hi = nlp.upper();
    if (nlp.num_residuals() == 0 || (hi - lo).maxCoeff() == 0.0) {
      // f is constant, or every input is fixed: the projected start is optimal.
      result->status = MpcSolveStatus::kSolved;
      result->message = nlp.num_residuals() == 0 ? "no residuals: f is constant" : "all variables are fixed";
      return;
    }
    Prepare(nlp);
    for (int i = 0; i < n; ++i) {
      if (lo[i] == hi[i]) continue;  // held by the SubsetManifold at the projected start
      problem_->SetParameterLowerBound(x_.data(), i, lo[i]);
      problem_->SetParameterUpperBound(x_.data(), i, hi[i]);
    }
    std::copy_n(result->z.data(), n, x_.begin());
    residual_->Bind(&nlp);

    options_.max_num_iterations = budget.max_iterations;
    options_.max_solver_time_in_seconds = budget.max_time_s;
    // Ceres' tests: |Δcost|/cost ≤ function_tolerance; ‖x − Π(x − ∇)‖∞ ≤ gradient_tolerance with
    // ∇ = Jᵀr (half of ∇f); ‖Δx‖ ≤ parameter_tolerance (‖x‖ + parameter_tolerance).
    options_.function_tolerance = budget.tolerance;
    options_.gradient_tolerance = budget.tolerance;
    options_.parameter_tolerance = budget.tolerance;
    ceres::Solve(options_, problem_.get(), &summary_);
    residual_->Bind(nullptr);

    std::copy_n(x_.begin(), n, result->z.data());
    result->iterations = summary_.num_successful_steps + summary_.num_unsuccessful_steps;
    switch (summary_.termination_type) {
      case ceres::CONVERGENCE:
      case ceres::USER_SUCCESS:
        result->status = MpcSolveStatus::kSolved;
        break;
      case ceres::NO_CONVERGENCE:
        // Ceres' two budget messages: "Maximum number of iterations reached. …" and
        // "Maximum solver time reached. …".
        result->status = summary_.message.find("time") != std::string::npos ? MpcSolveStatus::kTimeLimit
                                                                            : MpcSolveStatus::kIterationLimit;
        break;
      case ceres::FAILURE:
      case ceres::USER_FAILURE:
        result->status = MpcSolveStatus::kNumericalFailure;
        break;
      default:
        result->status = MpcSolveStatus::kFailed;
        break;
    }
    result->message = "Ceres: ";
    result->message += ceres::TerminationTypeToString(summary_.termination_type);
    result->message += " (";
    result->message += summary_.message;
    result->message += ")";
  }

  ceres::Solver::Options options_;
  ceres::Solver::Summary summary_;
  std::unique_ptr<ResidualFunction> residual_;  // declared before problem_: outlives it
  std::unique_ptr<ceres::Problem> problem_;
  std::vector<double> x_;
  std::vector<int> fixed_;
  int n_ = -1, m_ = -1;
};

}  // namespace

ISSMPC_PLUGIN_ENTRY(registrar) {
  issmpc::PluginDescriptor descriptor;
  descriptor.name = "ceres";
  descriptor.description =
      "Ceres Solver bounded Levenberg-Marquardt (dense QR) on the MPC's sum of squares, exact residual Jacobian";
  descriptor.options = Schema();
  registrar.Add<issmpc::MpcSolver, CeresMpcSolver>(std::move(descriptor));
}
