// mpc_solver/nlopt: the MPC's NLP (mpc.h: min ‖r(U)‖² + c over u_min ≤ u ≤ u_max, the
// single-shooting form of eqs. (mpc:fist_mpc)–(mpc:costfunction)) with one of NLopt's gradient-based
// local algorithms, chosen by its NLopt name as Drake does: the default LD_SLSQP
// (Kraft's sequential quadratic programming with a BFGS Hessian), or LD_MMA, LD_CCSAQ (Svanberg's
// moving asymptotes / conservative convex separable approximations), LD_LBFGS (Nocedal's
// limited-memory BFGS, bound-constrained variant), LD_TNEWTON* (Dembo–Steihaug truncated Newton)
// and LD_VAR1/LD_VAR2 (shifted limited-memory variable metric). All of them handle the input bounds
// as variable bounds; derivative-free (LN_, GN_) and meta algorithms (AUGLAG) are refused.
//
// Exact gradient (MpcNlp::Cost with the adjoint gradient). The nlopt::opt object is kept per plugin
// instance and rebuilt only when the number of variables changes.
#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <exception>
#include <limits>
#include <memory>
#include <new>
#include <nlopt.hpp>
#include <stdexcept>
#include <string>
#include <utility>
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

/// The selectable algorithms: NLopt's local, gradient-based methods with bound constraints.
const std::vector<std::pair<std::string, nlopt::algorithm>>& Algorithms() {
  static const std::vector<std::pair<std::string, nlopt::algorithm>> kAlgorithms = {
      {"LD_SLSQP", nlopt::LD_SLSQP},
      {"LD_MMA", nlopt::LD_MMA},
      {"LD_CCSAQ", nlopt::LD_CCSAQ},
      {"LD_LBFGS", nlopt::LD_LBFGS},
      {"LD_TNEWTON", nlopt::LD_TNEWTON},
      {"LD_TNEWTON_RESTART", nlopt::LD_TNEWTON_RESTART},
      {"LD_TNEWTON_PRECOND", nlopt::LD_TNEWTON_PRECOND},
      {"LD_TNEWTON_PRECOND_RESTART", nlopt::LD_TNEWTON_PRECOND_RESTART},
      {"LD_VAR1", nlopt::LD_VAR1},
      {"LD_VAR2", nlopt::LD_VAR2},
  };
  return kAlgorithms;
}

std::vector<std::string> AlgorithmNames() {
  std::vector<std::string> names;
  for (const auto& a : Algorithms()) names.push_back(a.first);
  return names;
}

const char* ResultName(nlopt::result r) {
  switch (r) {
    case nlopt::FAILURE:
      return "FAILURE";
    case nlopt::INVALID_ARGS:
      return "INVALID_ARGS";
    case nlopt::OUT_OF_MEMORY:
      return "OUT_OF_MEMORY";
    case nlopt::ROUNDOFF_LIMITED:
      return "ROUNDOFF_LIMITED";
    case nlopt::FORCED_STOP:
      return "FORCED_STOP";
    case nlopt::SUCCESS:
      return "SUCCESS";
    case nlopt::STOPVAL_REACHED:
      return "STOPVAL_REACHED";
    case nlopt::FTOL_REACHED:
      return "FTOL_REACHED";
    case nlopt::XTOL_REACHED:
      return "XTOL_REACHED";
    case nlopt::MAXEVAL_REACHED:
      return "MAXEVAL_REACHED";
    case nlopt::MAXTIME_REACHED:
      return "MAXTIME_REACHED";
    default:
      return "unknown NLopt result";
  }
}

std::vector<OptionSpec> Schema() {
  return {
      OptionSpec::String("algorithm", "LD_SLSQP",
                         "NLopt's name of the local gradient-based algorithm (all handle the input bounds). "
                         "The budget maps to maxeval = max_iterations (NLopt counts evaluations, so one "
                         "'iteration' here is one evaluation of the cost), maxtime = max_time_s, ftol_rel = "
                         "xtol_rel = tolerance; NLopt reports no iteration count, so the result's iterations "
                         "are the number of gradient evaluations",
                         AlgorithmNames()),
  };
}

class NloptMpcSolver final : public issmpc::MpcSolver {
 public:
  explicit NloptMpcSolver(const issmpc::Options& o) : algorithm_name_(o.GetString("algorithm")) {
    const auto& known = Algorithms();
    const auto it = std::find_if(known.begin(), known.end(), [&](const auto& a) { return a.first == algorithm_name_; });
    if (it == known.end()) {
      std::string list;
      for (const auto& a : known) list += (list.empty() ? "" : ", ") + a.first;
      throw issmpc::InputError("mpc_solver nlopt: algorithm '" + algorithm_name_ +
                               "' is not a gradient-based NLopt algorithm with bound constraints (allowed: " + list +
                               ")");
    }
    algorithm_ = it->second;
  }

 private:
  // NLopt's objective: f(x) and, when NLopt asks (grad != nullptr), the exact ∇f(x).
  static double Objective(unsigned, const double* x, double* grad, void* data) {
    auto* self = static_cast<NloptMpcSolver*>(data);
    try {
      if (grad != nullptr) ++self->gradient_evaluations_;
      return self->nlp_->Cost(x, grad);
    } catch (...) {
      // Kept and re-thrown after optimize(), so that MpcSolver::Solve reports the NLP's own message
      // (NLopt's C++ wrapper would replace it by "nlopt failure").
      self->pending_ = std::current_exception();
      self->opt_->force_stop();
      return std::numeric_limits<double>::quiet_NaN();
    }
  }

  // NLopt's vector constraint c(x) ≤ 0 (the NLP's output bounds) and, when asked, its Jacobian
  // (m × n row-major, as MpcNlp::Constraints writes it).
  static void Constraints(unsigned, double* c, unsigned, const double* x, double* grad, void* data) {
    auto* self = static_cast<NloptMpcSolver*>(data);
    try {
      self->nlp_->Constraints(x, c, grad);
    } catch (...) {
      self->pending_ = std::current_exception();
      self->opt_->force_stop();
    }
  }

  void Prepare(const MpcNlp& nlp) {
    const auto n = static_cast<unsigned>(nlp.num_variables());
    const auto m = static_cast<unsigned>(nlp.num_constraints());
    if (!opt_ || opt_->get_dimension() != n || m != constraints_) {
      opt_ = std::make_unique<nlopt::opt>(algorithm_, n);
      opt_->set_min_objective(&NloptMpcSolver::Objective, this);
      if (m > 0) opt_->add_inequality_mconstraint(&NloptMpcSolver::Constraints, this, std::vector<double>(m, 1e-9));
      constraints_ = m;
      x_.assign(n, 0.0);
      lower_.assign(n, 0.0);
      upper_.assign(n, 0.0);
    }
    std::copy_n(nlp.lower().data(), n, lower_.begin());
    std::copy_n(nlp.upper().data(), n, upper_.begin());
    opt_->set_lower_bounds(lower_);
    opt_->set_upper_bounds(upper_);
  }

  void DoSolve(MpcNlp& nlp, const issmpc::MpcSolverBudget& budget, MpcSolveResult* result) override {
    Prepare(nlp);
    opt_->set_maxeval(budget.max_iterations);
    opt_->set_maxtime(budget.max_time_s);  // NLopt's maxtime is wall-clock time
    opt_->set_ftol_rel(budget.tolerance);
    opt_->set_xtol_rel(budget.tolerance);
    const int n = nlp.num_variables();
    std::copy_n(result->z.data(), n, x_.begin());
    nlp_ = &nlp;
    gradient_evaluations_ = 0;
    pending_ = nullptr;

    nlopt::result r = nlopt::FAILURE;
    std::string what;
    double f = 0;
    try {
      r = opt_->optimize(x_, f);
    } catch (const nlopt::roundoff_limited&) {
      r = nlopt::ROUNDOFF_LIMITED;
    } catch (const nlopt::forced_stop&) {
      r = nlopt::FORCED_STOP;
    } catch (const std::bad_alloc&) {
      r = nlopt::OUT_OF_MEMORY;
    } catch (const std::invalid_argument& e) {
      r = nlopt::INVALID_ARGS;
      what = e.what();
    } catch (const std::runtime_error& e) {
      r = nlopt::FAILURE;
      what = e.what();
    }
    nlp_ = nullptr;
    result->iterations = gradient_evaluations_;
    if (pending_) {
      std::exception_ptr e = pending_;
      pending_ = nullptr;
      std::rethrow_exception(e);  // Solve() turns it into kFailed with its message
    }
    // NLopt leaves the best point found in x_ for every outcome.
    std::copy_n(x_.begin(), n, result->z.data());

    switch (r) {
      case nlopt::SUCCESS:
      case nlopt::STOPVAL_REACHED:
      case nlopt::FTOL_REACHED:
      case nlopt::XTOL_REACHED:
        result->status = MpcSolveStatus::kSolved;
        break;
      case nlopt::MAXEVAL_REACHED:
        result->status = MpcSolveStatus::kIterationLimit;
        break;
      case nlopt::MAXTIME_REACHED:
        result->status = MpcSolveStatus::kTimeLimit;
        break;
      // "Roundoff errors limited progress, … typically returns a useful result" (NLopt's
      // reference); MpcSolver::Solve still checks the point is finite.
      case nlopt::ROUNDOFF_LIMITED:
        result->status = MpcSolveStatus::kAcceptable;
        break;
      case nlopt::FAILURE:
        result->status = MpcSolveStatus::kNumericalFailure;
        break;
      default:
        result->status = MpcSolveStatus::kFailed;
        break;
    }
    result->message = "NLopt ";
    result->message += algorithm_name_;
    result->message += ": ";
    result->message += ResultName(r);
    if (!what.empty()) {
      result->message += " (";
      result->message += what;
      result->message += ")";
    }
  }

  /// NLopt's algorithms that take inequality constraints: SLSQP, MMA, CCSAQ.
  std::string DoCheckConstraintSupport(int /*num_constraints*/) const override {
    if (algorithm_ == nlopt::LD_SLSQP || algorithm_ == nlopt::LD_MMA || algorithm_ == nlopt::LD_CCSAQ) return "";
    return "mpc_solver nlopt: algorithm " + algorithm_name_ +
           " takes bound constraints only; output constraints need LD_SLSQP, LD_MMA or LD_CCSAQ";
  }

  std::string algorithm_name_;
  nlopt::algorithm algorithm_ = nlopt::LD_SLSQP;
  unsigned constraints_ = 0;  // the constraint count opt_ was made for
  std::unique_ptr<nlopt::opt> opt_;
  std::vector<double> x_, lower_, upper_;
  MpcNlp* nlp_ = nullptr;
  int gradient_evaluations_ = 0;
  std::exception_ptr pending_;
};

}  // namespace

ISSMPC_PLUGIN_ENTRY(registrar) {
  issmpc::PluginDescriptor descriptor;
  descriptor.name = "nlopt";
  descriptor.description =
      "NLopt local gradient-based algorithm (default LD_SLSQP) on the MPC's bound-constrained NLP, exact gradient";
  descriptor.options = Schema();
  registrar.Add<issmpc::MpcSolver, NloptMpcSolver>(std::move(descriptor));
}
