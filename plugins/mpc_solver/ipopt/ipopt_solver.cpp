// mpc_solver/ipopt: the MPC's NLP (mpc.h: min ‖r(U)‖² + c over u_min ≤ u ≤ u_max, the
// single-shooting form of eqs. (mpc:fist_mpc)–(mpc:costfunction)) solved by Ipopt 3.11's primal-dual
// interior-point method (Wächter & Biegler 2006) through its TNLP interface: n = N·n_u variables,
// the input bounds as variable bounds, the NLP's general constraints (output bounds, MpcNlp::Constraints)
// as g(x) ≤ 0 with a dense Jacobian, exact gradient, and as Hessian either the NLP's exact one (no
// constraints), its Gauss–Newton 2JᵀJ or Ipopt's limited-memory BFGS.
//
// One IpoptApplication and one TNLP per plugin instance (created in the constructor); a solve only
// binds the NLP and the result to the TNLP and re-runs Ipopt. Ipopt writes nothing to the terminal:
// the application is built without a console journal.
//
// Warm start (MpcController passes the shifted previous plan): with `warm_start`, Ipopt starts from
// the given point with warm_start_init_point = yes; the bound multipliers are estimated from the
// gradient at the start (∇f = z_L − z_U at a KKT point of a box-constrained problem, so
// z_L = max(∇f, 0), z_U = max(−∇f, 0)), and the push away from the bounds is small
// (warm_start_bound_push), so a start with inputs at a bound (saturated plan) is not moved far into
// the interior. Values are from the measurement in tests/mpc_solver_conformance_test.cpp
// (MpcSolverMeasurement.DISABLED_IpoptWarmStartTuning): on 60 closed-loop solves of the paper's MPC
// on the fixture LSTM, 216 iterations with these defaults against 379 for a cold start.
#include <Eigen/Core>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <coin/IpIpoptApplication.hpp>
#include <coin/IpSolveStatistics.hpp>
#include <coin/IpTNLP.hpp>
#include <cstdio>
#include <limits>
#include <string>
#include <thread>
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
using Clock = std::chrono::steady_clock;

enum class HessianMode { kAuto, kExact, kGaussNewton, kLbfgs };

const char* ReturnStatusName(Ipopt::ApplicationReturnStatus s) {
  switch (s) {
    case Ipopt::Solve_Succeeded:
      return "Solve_Succeeded";
    case Ipopt::Solved_To_Acceptable_Level:
      return "Solved_To_Acceptable_Level";
    case Ipopt::Infeasible_Problem_Detected:
      return "Infeasible_Problem_Detected";
    case Ipopt::Search_Direction_Becomes_Too_Small:
      return "Search_Direction_Becomes_Too_Small";
    case Ipopt::Diverging_Iterates:
      return "Diverging_Iterates";
    case Ipopt::User_Requested_Stop:
      return "User_Requested_Stop";
    case Ipopt::Feasible_Point_Found:
      return "Feasible_Point_Found";
    case Ipopt::Maximum_Iterations_Exceeded:
      return "Maximum_Iterations_Exceeded";
    case Ipopt::Restoration_Failed:
      return "Restoration_Failed";
    case Ipopt::Error_In_Step_Computation:
      return "Error_In_Step_Computation";
    case Ipopt::Maximum_CpuTime_Exceeded:
      return "Maximum_CpuTime_Exceeded";
    case Ipopt::Not_Enough_Degrees_Of_Freedom:
      return "Not_Enough_Degrees_Of_Freedom";
    case Ipopt::Invalid_Problem_Definition:
      return "Invalid_Problem_Definition";
    case Ipopt::Invalid_Option:
      return "Invalid_Option";
    case Ipopt::Invalid_Number_Detected:
      return "Invalid_Number_Detected";
    case Ipopt::Unrecoverable_Exception:
      return "Unrecoverable_Exception";
    case Ipopt::NonIpopt_Exception_Thrown:
      return "NonIpopt_Exception_Thrown";
    case Ipopt::Insufficient_Memory:
      return "Insufficient_Memory";
    case Ipopt::Internal_Error:
      return "Internal_Error";
  }
  return "unknown Ipopt status";
}

bool AllFinite(const double* v, int n) {
  for (int i = 0; i < n; ++i) {
    if (!std::isfinite(v[i])) return false;
  }
  return true;
}

/// The MpcNlp seen by Ipopt. Bound to one NLP and one result for the duration of a solve; the
/// Hessian and gradient buffers only grow, so repeated solves of one size do not allocate here.
class MpcTnlp final : public Ipopt::TNLP {
 public:
  void Bind(MpcNlp* nlp, MpcSolveResult* result, HessianMode mode, bool estimate_multipliers,
            Clock::time_point deadline) {
    nlp_ = nlp;
    result_ = result;
    mode_ = mode;
    estimate_multipliers_ = estimate_multipliers;
    deadline_ = deadline;
    time_stopped_ = false;
    finalized_ = false;
    last_iteration_ = 0;
    const auto n = static_cast<std::size_t>(nlp->num_variables());
    const auto m = static_cast<std::size_t>(nlp->num_constraints());
    if (gradient_.size() < n) gradient_.resize(n);
    if (constraints_.size() < m) constraints_.resize(m);
    if (mode != HessianMode::kLbfgs && hessian_.size() < n * n) hessian_.resize(n * n);
  }
  void Unbind() {
    nlp_ = nullptr;
    result_ = nullptr;
  }
  bool time_stopped() const { return time_stopped_; }
  bool finalized() const { return finalized_; }
  int last_iteration() const { return last_iteration_; }

  bool get_nlp_info(Ipopt::Index& n, Ipopt::Index& m, Ipopt::Index& nnz_jac_g, Ipopt::Index& nnz_h_lag,
                    IndexStyleEnum& index_style) override {
    n = nlp_->num_variables();
    m = nlp_->num_constraints();  // the input bounds are variable bounds; g(x) ≤ 0: output bounds
    nnz_jac_g = m * n;            // dense, row by row
    nnz_h_lag = mode_ == HessianMode::kLbfgs ? 0 : n * (n + 1) / 2;  // dense lower triangle
    index_style = C_STYLE;
    return true;
  }

  bool get_bounds_info(Ipopt::Index n, Ipopt::Number* x_l, Ipopt::Number* x_u, Ipopt::Index m, Ipopt::Number* g_l,
                       Ipopt::Number* g_u) override {
    std::copy_n(nlp_->lower().data(), n, x_l);
    std::copy_n(nlp_->upper().data(), n, x_u);
    std::fill_n(g_l, m, -2e19);  // below Ipopt's nlp_lower_bound_inf: no lower bound
    std::fill_n(g_u, m, 0.0);
    return true;
  }

  bool get_starting_point(Ipopt::Index n, bool init_x, Ipopt::Number* x, bool init_z, Ipopt::Number* z_L,
                          Ipopt::Number* z_U, Ipopt::Index m, bool init_lambda, Ipopt::Number* lambda) override {
    if (init_lambda) std::fill_n(lambda, m, 0.0);  // warm start: the output constraints start inactive
    if (init_x) std::copy_n(result_->z.data(), n, x);
    if (init_z) {
      // Box-constrained KKT: ∇f(x*) = z_L − z_U with z_L, z_U ≥ 0 and complementarity, so the
      // gradient at a warm start near x* splits into the two multiplier vectors. Ipopt lifts each
      // to at least warm_start_mult_bound_push.
      std::fill_n(z_L, n, 0.0);
      std::fill_n(z_U, n, 0.0);
      if (estimate_multipliers_) {
        nlp_->Cost(result_->z.data(), gradient_.data());
        if (AllFinite(gradient_.data(), n)) {
          for (Ipopt::Index i = 0; i < n; ++i) {
            z_L[i] = std::max(gradient_[i], 0.0);
            z_U[i] = std::max(-gradient_[i], 0.0);
          }
        }
      }
    }
    return true;
  }

  bool eval_f(Ipopt::Index, const Ipopt::Number* x, bool, Ipopt::Number& obj_value) override {
    obj_value = nlp_->Cost(x, nullptr);
    return std::isfinite(obj_value);  // false: Ipopt shortens the step instead of using a NaN
  }

  bool eval_grad_f(Ipopt::Index n, const Ipopt::Number* x, bool, Ipopt::Number* grad_f) override {
    const double f = nlp_->Cost(x, grad_f);
    return std::isfinite(f) && AllFinite(grad_f, n);
  }

  bool eval_g(Ipopt::Index, const Ipopt::Number* x, bool, Ipopt::Index m, Ipopt::Number* g) override {
    if (m == 0) return true;
    nlp_->Constraints(x, g, nullptr);
    return AllFinite(g, m);
  }

  bool eval_jac_g(Ipopt::Index n, const Ipopt::Number* x, bool, Ipopt::Index m, Ipopt::Index, Ipopt::Index* iRow,
                  Ipopt::Index* jCol, Ipopt::Number* values) override {
    if (m == 0) return true;
    if (values == nullptr) {  // structure: dense, row by row (the row-major order of MpcNlp::Constraints)
      Ipopt::Index k = 0;
      for (Ipopt::Index i = 0; i < m; ++i) {
        for (Ipopt::Index j = 0; j < n; ++j, ++k) {
          iRow[k] = i;
          jCol[k] = j;
        }
      }
      return true;
    }
    nlp_->Constraints(x, constraints_.data(), values);
    return AllFinite(values, m * n);
  }

  bool eval_h(Ipopt::Index n, const Ipopt::Number* x, bool, Ipopt::Number obj_factor, Ipopt::Index,
              const Ipopt::Number*, bool, Ipopt::Index, Ipopt::Index* iRow, Ipopt::Index* jCol,
              Ipopt::Number* values) override {
    if (values == nullptr) {  // structure: the dense lower triangle, row by row
      Ipopt::Index k = 0;
      for (Ipopt::Index i = 0; i < n; ++i) {
        for (Ipopt::Index j = 0; j <= i; ++j, ++k) {
          iRow[k] = i;
          jCol[k] = j;
        }
      }
      return true;
    }
    // ∇²L = σ_f ∇²f: without constraints exact (or 2JᵀJ); with output constraints the Gauss–Newton
    // Hessian leaves out their curvature Σ λ_j ∇²c_j (a Gauss–Newton SQP step; hessian: exact is
    // refused for such problems, DoCheckConstraintSupport).
    if (mode_ == HessianMode::kGaussNewton) {
      nlp_->GaussNewtonHessian(x, hessian_.data());
    } else {
      nlp_->Hessian(x, hessian_.data());
    }
    Ipopt::Index k = 0;
    for (Ipopt::Index i = 0; i < n; ++i) {
      for (Ipopt::Index j = 0; j <= i; ++j, ++k) values[k] = obj_factor * hessian_[static_cast<std::size_t>(i) * n + j];
    }
    return AllFinite(values, k);
  }

  void finalize_solution(Ipopt::SolverReturn, Ipopt::Index n, const Ipopt::Number* x, const Ipopt::Number*,
                         const Ipopt::Number*, Ipopt::Index, const Ipopt::Number*, const Ipopt::Number*, Ipopt::Number,
                         const Ipopt::IpoptData*, Ipopt::IpoptCalculatedQuantities*) override {
    std::copy_n(x, n, result_->z.data());
    finalized_ = true;
  }

  bool intermediate_callback(Ipopt::AlgorithmMode, Ipopt::Index iter, Ipopt::Number, Ipopt::Number, Ipopt::Number,
                             Ipopt::Number, Ipopt::Number, Ipopt::Number, Ipopt::Number, Ipopt::Number, Ipopt::Index,
                             const Ipopt::IpoptData*, Ipopt::IpoptCalculatedQuantities*) override {
    last_iteration_ = iter;
    // The wall-clock budget (Ipopt 3.11 only has a CPU-time limit): stop between iterations.
    if (Clock::now() >= deadline_) {
      time_stopped_ = true;
      return false;
    }
    return true;
  }

 private:
  MpcNlp* nlp_ = nullptr;
  MpcSolveResult* result_ = nullptr;
  HessianMode mode_ = HessianMode::kExact;
  bool estimate_multipliers_ = true;
  Clock::time_point deadline_;
  bool time_stopped_ = false, finalized_ = false;
  int last_iteration_ = 0;
  std::vector<double> gradient_, hessian_, constraints_;
};

std::vector<OptionSpec> Schema() {
  const double kInf = std::numeric_limits<double>::infinity();
  return {
      OptionSpec::String("hessian", "auto",
                         "second derivatives Ipopt uses: exact = the NLP's exact Hessian of the MPC cost "
                         "(forward-over-adjoint), gauss_newton = 2 J^T J from the residual Jacobian (positive "
                         "semidefinite, no second derivatives of the model), lbfgs = Ipopt's limited-memory BFGS "
                         "(hessian_approximation = limited-memory, gradient only), auto = exact when the NLP has "
                         "it (the LSTM), else gauss_newton (a model class without a second-order kernel)",
                         {"auto", "exact", "gauss_newton", "lbfgs"}),
      OptionSpec::Bool("warm_start", true,
                       "start from the given plan with Ipopt's warm_start_init_point = yes and bound multipliers "
                       "estimated from the gradient there; false = Ipopt's cold start (bound_push, bound_frac = "
                       "1e-2 move the start into the interior, multipliers 1)"),
      OptionSpec::Double("warm_start_bound_push", 1e-8,
                         "Ipopt's warm_start_bound_push and warm_start_bound_frac: how far (absolute, and as a "
                         "fraction of the bound interval) a warm start is pushed off a bound into the interior. "
                         "Measured on 60 closed-loop solves of the paper's MPC on the fixture LSTM (exact Hessian): "
                         "1e-2..1e-8 alike (211-217 iterations); 1e-8 was best on warm starts at saturated optima",
                         0.0, 0.5, true),
      OptionSpec::Double("warm_start_mult_bound_push", 1e-6,
                         "Ipopt's warm_start_mult_bound_push: the smallest bound multiplier of a warm start (the "
                         "gradient estimate is lifted to it); 1e-6 measured slightly better than Ipopt's 1e-3",
                         0.0, kInf, true),
      OptionSpec::Double("mu_init", 1e-6,
                         "Ipopt's initial barrier parameter with warm_start (small: the warm start is already near "
                         "the solution). Measured on the 60 closed-loop solves: 1e-6 -> 216 iterations, 1e-4 -> "
                         "244, 1e-2 -> 312, 0.1 -> 288, cold start -> 379; without warm_start Ipopt's default 0.1 "
                         "is used",
                         0.0, kInf, true),
      OptionSpec::String("mu_strategy", "monotone",
                         "Ipopt's barrier update: monotone (Fiacco-McCormick) or adaptive (Mehrotra-type probing)",
                         {"monotone", "adaptive"}),
      OptionSpec::Int("mumps_mem_percent", 10,
                      "Ipopt's mumps_mem_percent: extra MUMPS workspace over its estimate, percent. Ipopt's "
                      "default 1000 allocates (and the C library returns) about 10x the needed memory in every "
                      "factorisation; on the MPC (n = 10) 10 measured 2-3x faster per solve, 0-50 alike",
                      0, 1000),
      OptionSpec::Int("min_refinement_steps", 0,
                      "Ipopt's min_refinement_steps: iterative-refinement steps always taken on each KKT solve "
                      "(Ipopt's default 1; more are still taken while the residual test fails, up to "
                      "max_refinement_steps = 10). Every MUMPS call costs about 60 us of fixed overhead here "
                      "(MUMPS 5.5's per-call structure accounting, callgrind), so 0 measured 20-25 % faster per "
                      "solve of the paper's MPC with the same iterations and optimum",
                      0, 10),
      OptionSpec::Double("acceptable_tol", 1e-6,
                         "Ipopt's acceptable_tol: after acceptable_iter (15) iterations at this looser level the "
                         "solve ends as 'acceptable'; raised to the budget's tolerance when that is larger",
                         0.0, kInf, true),
  };
}

class IpoptMpcSolver final : public issmpc::MpcSolver {
 public:
  explicit IpoptMpcSolver(const issmpc::Options& o)
      : warm_start_(o.GetBool("warm_start")),
        acceptable_tol_(o.GetDouble("acceptable_tol")),
        app_(new Ipopt::IpoptApplication(/*create_console_out=*/false)),
        tnlp_(new MpcTnlp()) {
    const std::string& h = o.GetString("hessian");
    if (h == "auto") {
      mode_ = HessianMode::kAuto;
    } else if (h == "exact") {
      mode_ = HessianMode::kExact;
    } else if (h == "gauss_newton") {
      mode_ = HessianMode::kGaussNewton;
    } else if (h == "lbfgs") {
      mode_ = HessianMode::kLbfgs;
    } else {
      throw issmpc::InputError("mpc_solver ipopt: hessian '" + h + "' is not one of auto, exact, gauss_newton, lbfgs");
    }
    // Exceptions from the NLP (e.g. InputError) reach MpcSolver::Solve, which reports them.
    app_->RethrowNonIpoptException(true);
    SetInt("print_level", 0);
    SetString("sb", "yes");  // no copyright banner
    SetString("linear_solver", "mumps");
    SetInt("mumps_mem_percent", static_cast<int>(o.GetInt("mumps_mem_percent")));
    SetInt("min_refinement_steps", static_cast<int>(o.GetInt("min_refinement_steps")));
    SetString("hessian_approximation", mode_ == HessianMode::kLbfgs ? "limited-memory" : "exact");
    SetString("mu_strategy", o.GetString("mu_strategy"));
    if (warm_start_) {
      const double push = o.GetDouble("warm_start_bound_push");
      SetString("warm_start_init_point", "yes");
      SetNumber("warm_start_bound_push", push);
      SetNumber("warm_start_bound_frac", push);
      SetNumber("warm_start_slack_bound_push", push);
      SetNumber("warm_start_slack_bound_frac", push);
      SetNumber("warm_start_mult_bound_push", o.GetDouble("warm_start_mult_bound_push"));
      SetNumber("mu_init", o.GetDouble("mu_init"));
    }
    const Ipopt::ApplicationReturnStatus init = app_->Initialize("");  // "": no ipopt.opt file is read
    if (init != Ipopt::Solve_Succeeded) {
      throw issmpc::InputError(std::string("mpc_solver ipopt: Ipopt did not initialise (") + ReturnStatusName(init) +
                               ")");
    }
  }

 private:
  void SetString(const char* key, const std::string& value) {
    if (!app_->Options()->SetStringValue(key, value)) {
      throw issmpc::InputError(std::string("mpc_solver ipopt: Ipopt refused option ") + key + " = " + value);
    }
  }
  void SetInt(const char* key, int value) {
    if (!app_->Options()->SetIntegerValue(key, value)) {
      throw issmpc::InputError(std::string("mpc_solver ipopt: Ipopt refused option ") + key + " = " +
                               std::to_string(value));
    }
  }
  void SetNumber(const char* key, double value) {
    if (!app_->Options()->SetNumericValue(key, value)) {
      throw issmpc::InputError(std::string("mpc_solver ipopt: Ipopt refused option ") + key + " = " +
                               std::to_string(value));
    }
  }
  void ApplyBudget(const issmpc::MpcSolverBudget& budget) {
    if (budget_set_ && budget.max_iterations == budget_.max_iterations && budget.max_time_s == budget_.max_time_s &&
        budget.tolerance == budget_.tolerance) {
      return;  // the options list is unchanged: no string work per solve
    }
    SetInt("max_iter", budget.max_iterations);
    SetNumber("tol", budget.tolerance);
    SetNumber("acceptable_tol", std::max(acceptable_tol_, budget.tolerance));
    // Ipopt 3.11 measures CPU time of the whole process (getrusage), which grows faster than wall
    // time when other threads work, so a limit of max_time_s would stop solves early in a parallel
    // run. The wall-clock budget is enforced by the TNLP's intermediate_callback; the CPU limit is
    // only a backstop that cannot fire before it.
    const unsigned threads = std::max(1u, std::thread::hardware_concurrency());
    SetNumber("max_cpu_time", budget.max_time_s * threads);
    budget_ = budget;
    budget_set_ = true;
  }

  void DoSolve(MpcNlp& nlp, const issmpc::MpcSolverBudget& budget, MpcSolveResult* result) override {
    if ((nlp.upper() - nlp.lower()).maxCoeff() == 0.0) {
      // Every input is fixed (u_min = u_max): the projected start is the only feasible point, and
      // Ipopt would refuse a problem without degrees of freedom.
      result->status = MpcSolveStatus::kSolved;
      result->message = "all variables are fixed by their bounds";
      return;
    }
    ApplyBudget(budget);
    const Clock::time_point start = Clock::now();
    // auto: exact when the NLP has it and no general constraints (whose curvature is not computed).
    const bool fell_back = mode_ == HessianMode::kAuto && (!nlp.has_exact_hessian() || nlp.num_constraints() > 0);
    const HessianMode mode = mode_ != HessianMode::kAuto ? mode_
                             : fell_back                 ? HessianMode::kGaussNewton
                                                         : HessianMode::kExact;
    tnlp_->Bind(&nlp, result, mode, warm_start_,
                start + std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(budget.max_time_s)));
    struct UnbindOnExit {
      MpcTnlp* t;
      ~UnbindOnExit() { t->Unbind(); }
    } unbind{Ipopt::GetRawPtr(tnlp_)};
    // OptimizeTNLP, not ReOptimizeTNLP: reusing the algorithm objects measured no faster here
    // (the time goes to MUMPS' and Ipopt's per-solve allocations and timers).
    const Ipopt::ApplicationReturnStatus status = app_->OptimizeTNLP(tnlp_);

    const Ipopt::SmartPtr<Ipopt::SolveStatistics> stats = app_->Statistics();
    result->iterations = Ipopt::IsValid(stats) ? stats->IterationCount() : tnlp_->last_iteration();
    switch (status) {
      case Ipopt::Solve_Succeeded:
        result->status = MpcSolveStatus::kSolved;
        break;
      case Ipopt::Solved_To_Acceptable_Level:
        result->status = MpcSolveStatus::kAcceptable;
        break;
      case Ipopt::Maximum_Iterations_Exceeded:
        result->status = MpcSolveStatus::kIterationLimit;
        break;
      case Ipopt::Maximum_CpuTime_Exceeded:
        result->status = MpcSolveStatus::kTimeLimit;
        break;
      case Ipopt::User_Requested_Stop:
        result->status = tnlp_->time_stopped() ? MpcSolveStatus::kTimeLimit : MpcSolveStatus::kFailed;
        break;
      case Ipopt::Search_Direction_Becomes_Too_Small:
      case Ipopt::Diverging_Iterates:
      case Ipopt::Restoration_Failed:
      case Ipopt::Error_In_Step_Computation:
      case Ipopt::Invalid_Number_Detected:
      case Ipopt::Infeasible_Problem_Detected:
        result->status = MpcSolveStatus::kNumericalFailure;
        break;
      default:
        result->status = MpcSolveStatus::kFailed;
        break;
    }
    result->message = "Ipopt: ";
    result->message += ReturnStatusName(status);
    if (status == Ipopt::User_Requested_Stop && tnlp_->time_stopped()) {
      result->message += " (wall-clock budget max_time_s reached)";
    }
    if (!tnlp_->finalized()) result->message += "; no iterate returned, the start is kept";
    if (fell_back) {
      result->message += nlp.num_constraints() > 0 ? "; Gauss-Newton Hessian (hessian: auto, output constraints)"
                                                   : "; Gauss-Newton Hessian (hessian: auto, the NLP has no exact one)";
    }
  }

  std::string DoCheckConstraintSupport(int /*num_constraints*/) const override {
    if (mode_ != HessianMode::kExact) return "";
    return "mpc_solver ipopt: hessian: exact does not take output constraints (the second derivatives of the "
           "constraints are not computed); use hessian: auto (Gauss-Newton with constraints), gauss_newton or lbfgs";
  }

  std::string DoCheckHessianSupport(bool has_exact_hessian) const override {
    if (has_exact_hessian || mode_ != HessianMode::kExact) return "";
    return "mpc_solver ipopt: hessian: exact was asked for, but this MPC has no exact Hessian (its model class has no "
           "second-order kernel: Gauss-Newton only); use hessian: auto, gauss_newton or lbfgs";
  }

  HessianMode mode_ = HessianMode::kExact;
  bool warm_start_;
  double acceptable_tol_;
  Ipopt::SmartPtr<Ipopt::IpoptApplication> app_;
  Ipopt::SmartPtr<MpcTnlp> tnlp_;
  issmpc::MpcSolverBudget budget_;
  bool budget_set_ = false;
};

}  // namespace

ISSMPC_PLUGIN_ENTRY(registrar) {
  issmpc::PluginDescriptor descriptor;
  descriptor.name = "ipopt";
  descriptor.description =
      "Ipopt 3.11 interior point (MUMPS) on the MPC's bound-constrained NLP: exact gradient, exact / Gauss-Newton / "
      "L-BFGS Hessian, warm start from the shifted plan";
  descriptor.options = Schema();
  descriptor.thread_safe = false;  // MUMPS (sequential, with its fake MPI) keeps global state
  registrar.Add<issmpc::MpcSolver, IpoptMpcSolver>(std::move(descriptor));
}
