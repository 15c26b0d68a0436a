// Test-only mpc_solver "fault" (injected faults): a compact solver for the MPC's
// bound-constrained sum of squares (mpc.h, MpcNlp: min ‖r(z)‖² + c, lo ≤ z ≤ hi) that misbehaves on
// purpose at chosen solves, so that the seam (MpcSolver::Solve), the controller's fallback
// (MpcController::Step: the shifted previous plan) and the closed loop's bookkeeping are exercised
// on the paper's closed loop. Built into <build>/test-plugins only, never into the plugin folder.
//
// The solver: projected Gauss–Newton with Levenberg–Marquardt damping (Bertsekas' projected Newton
// on the free variables: a variable at a bound whose gradient pushes it outward is held there),
// an Armijo search along the projected arc, and a projected-gradient step when the Gauss–Newton
// direction does not descend. Exact Jacobian (MpcNlp::Residuals), no finite differences.
//
// Faults, by solve index n = the n-th call of DoSolve on this instance, counted from 0 (in the
// closed loop the controller's n-th step, i.e. sample k_start + n):
//   fail      status kFailed with a message ("injected fault: failure at solve n")
//   nonfinite status kSolved with NaN/Inf in the point: a lying solver, the seam must refuse it
//   slow      solves, then sleeps past max_time_s and reports kTimeLimit (or, with
//             slow_reports_solved, claims kSolved: the seam must still count it as late)
//   throw     DoSolve throws std::runtime_error: the seam must turn it into kFailed
// Every injected fault's message starts with "injected fault: <kind>" so tests can count them.
#include <Eigen/Cholesky>
#include <Eigen/Core>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <limits>
#include <set>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include "issmpc/error.h"
#include "issmpc/mpc.h"
#include "issmpc/options.h"
#include "issmpc/plugin.h"
#include "issmpc/rng.h"

namespace {

using issmpc::MpcNlp;
using issmpc::MpcSolveResult;
using issmpc::MpcSolveStatus;
using issmpc::OptionSpec;

/// Stream of the random faults: Rng(seed, kFaultStream), two draws per solve (Uniform() decides
/// whether solve n is faulty, UniformInt(0, 3) which kind: 0 fail, 1 nonfinite, 2 slow, 3 throw).
constexpr std::uint64_t kFaultStream = 0xFA17;

enum class Fault { kNone, kFail, kNonFinite, kSlow, kThrow };

const char* FaultName(Fault f) {
  switch (f) {
    case Fault::kFail:
      return "failure";
    case Fault::kNonFinite:
      return "nonfinite";
    case Fault::kSlow:
      return "slow";
    case Fault::kThrow:
      return "throw";
    case Fault::kNone:
      break;
  }
  return "none";
}

std::set<std::int64_t> StepSet(const issmpc::Options& o, const std::string& key) {
  std::set<std::int64_t> out;
  for (double v : o.GetDoubleList(key)) {
    if (!(v >= 0) || v != std::floor(v) || v > 1e12) {
      throw issmpc::InputError("mpc_solver fault: " + key + " must list solve indices (integers >= 0), got " +
                               std::to_string(v));
    }
    out.insert(static_cast<std::int64_t>(v));
  }
  return out;
}

std::vector<OptionSpec> Schema() {
  return {
      OptionSpec::DoubleList("fail_steps", {},
                             "Solve indices (0 = first solve of this instance) that return status "
                             "'failed' with the message 'injected fault: failure ...'.",
                             0.0),
      OptionSpec::DoubleList("nonfinite_steps", {},
                             "Solve indices whose returned point holds NaN and +Inf while the "
                             "status claims 'solved' (the seam must refuse the point).",
                             0.0),
      OptionSpec::DoubleList("slow_steps", {},
                             "Solve indices that sleep until 1.1 max_time_s + 5 ms have passed and "
                             "then report 'time_limit' (see slow_reports_solved).",
                             0.0),
      OptionSpec::DoubleList("throw_steps", {}, "Solve indices at which the solver throws std::runtime_error.", 0.0),
      OptionSpec::Double("random_fault_fraction", 0.0,
                         "Probability that a solve is faulty, drawn per solve from "
                         "Rng(seed, 0xFA17): Uniform() < fraction, kind = UniformInt(0, 3) (fail, nonfinite, slow, "
                         "throw); both numbers are drawn at every solve.",
                         0.0, 1.0),
      OptionSpec::Int("seed", 1, "Seed of the random faults.", 0, 9.2e18),
      OptionSpec::Bool("slow_reports_solved", false,
                       "A slow solve claims 'solved' instead of 'time_limit' (a solver "
                       "that does not watch its clock): the seam must still mark it late."),
  };
}

class FaultSolver final : public issmpc::MpcSolver {
 public:
  explicit FaultSolver(const issmpc::Options& o)
      : fail_(StepSet(o, "fail_steps")),
        nonfinite_(StepSet(o, "nonfinite_steps")),
        slow_(StepSet(o, "slow_steps")),
        throw_(StepSet(o, "throw_steps")),
        fraction_(o.GetDouble("random_fault_fraction")),
        slow_reports_solved_(o.GetBool("slow_reports_solved")),
        rng_(static_cast<std::uint64_t>(o.GetInt("seed")), kFaultStream) {}

 private:
  Fault Draw(std::int64_t n) {
    const double u = rng_.Uniform();
    const std::int64_t kind = rng_.UniformInt(0, 3);
    if (fail_.count(n)) return Fault::kFail;
    if (nonfinite_.count(n)) return Fault::kNonFinite;
    if (slow_.count(n)) return Fault::kSlow;
    if (throw_.count(n)) return Fault::kThrow;
    if (u < fraction_) return static_cast<Fault>(1 + kind);
    return Fault::kNone;
  }

  void DoSolve(MpcNlp& nlp, const issmpc::MpcSolverBudget& budget, MpcSolveResult* result) override {
    const auto start = std::chrono::steady_clock::now();
    const std::int64_t n = solves_++;
    const Fault fault = Draw(n);
    const std::string tag = std::string("injected fault: ") + FaultName(fault) + " at solve " + std::to_string(n);
    if (fault == Fault::kThrow) throw std::runtime_error(tag);
    if (fault == Fault::kFail) {
      result->status = MpcSolveStatus::kFailed;
      result->message = tag;
      return;
    }
    Solve(nlp, budget, start, result);
    if (fault == Fault::kNonFinite) {
      result->z[0] = std::numeric_limits<double>::quiet_NaN();
      if (result->z.size() > 1) result->z[1] = std::numeric_limits<double>::infinity();
      result->status = MpcSolveStatus::kSolved;
      result->message = tag;
    } else if (fault == Fault::kSlow) {
      const auto until = start + std::chrono::duration<double>(1.1 * budget.max_time_s + 5e-3);
      std::this_thread::sleep_until(until);
      result->status = slow_reports_solved_ ? MpcSolveStatus::kSolved : MpcSolveStatus::kTimeLimit;
      result->message = tag + " (slept past max_time_s = " + std::to_string(budget.max_time_s) + " s)";
    }
  }

  /// Projected Gauss–Newton / Levenberg–Marquardt from result->z (already projected by the seam).
  void Solve(MpcNlp& nlp, const issmpc::MpcSolverBudget& budget, std::chrono::steady_clock::time_point start,
             MpcSolveResult* result) {
    const int nv = nlp.num_variables(), m = nlp.num_residuals();
    const Eigen::VectorXd& lo = nlp.lower();
    const Eigen::VectorXd& hi = nlp.upper();
    if (r_.size() != m || g_.size() != nv) {  // work arrays: sized once per problem shape
      r_.resize(m);
      J_.resize(nv, m);
      g_.resize(nv);
      d_.resize(nv);
      trial_.resize(nv);
      H_.resize(nv, nv);
      free_.resize(nv);
    }
    Eigen::VectorXd& z = result->z;
    // Row-major m × nv Jacobian = the column-major nv × m Jᵀ.
    auto eval = [&](const Eigen::VectorXd& x) {
      nlp.Residuals(x.data(), r_.data(), J_.data());
      return r_.squaredNorm() + nlp.constant_cost();
    };
    double f = eval(z);
    double mu = 1e-6;
    for (int it = 0;; ++it) {
      result->iterations = it;
      if (!std::isfinite(f)) {
        result->status = MpcSolveStatus::kNumericalFailure;
        result->message = "the cost is not finite";
        return;
      }
      g_.noalias() = 2.0 * J_ * r_;  // ∇f = 2 Jᵀ r (J_ holds Jᵀ)
      // Projected-gradient stationarity: ‖P(z − ∇f) − z‖∞.
      double pg = 0;
      for (int i = 0; i < nv; ++i) pg = std::max(pg, std::abs(std::clamp(z[i] - g_[i], lo[i], hi[i]) - z[i]));
      if (pg <= std::sqrt(budget.tolerance) * 1e-2 * (1.0 + f)) {
        result->status = MpcSolveStatus::kSolved;
        result->message = "projected gradient below tolerance";
        return;
      }
      if (it >= budget.max_iterations) {
        result->status = MpcSolveStatus::kIterationLimit;
        result->message = "max_iterations reached";
        return;
      }
      if (std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count() > budget.max_time_s) {
        result->status = MpcSolveStatus::kTimeLimit;
        result->message = "max_time_s reached";
        return;
      }
      // Free variables: not at a bound with the gradient pushing outward (Bertsekas).
      const double eps = 1e-12;
      for (int i = 0; i < nv; ++i)
        free_[i] = !((z[i] <= lo[i] + eps && g_[i] > 0) || (z[i] >= hi[i] - eps && g_[i] < 0));
      H_.noalias() = 2.0 * J_ * J_.transpose();  // Gauss–Newton 2 JᵀJ
      for (int i = 0; i < nv; ++i)
        for (int j = 0; j < nv; ++j)
          if (!free_[i] || !free_[j]) H_(i, j) = (i == j) ? 1.0 : 0.0;
      H_.diagonal().array() += mu * (1.0 + H_.diagonal().array());
      d_ = -g_;
      for (int i = 0; i < nv; ++i)
        if (!free_[i]) d_[i] = 0;
      H_.llt().solveInPlace(d_);
      for (int i = 0; i < nv; ++i)
        if (!free_[i]) d_[i] = -g_[i];  // projected-gradient component on the held variables
      // Armijo search along the projected arc z(α) = P(z + α d).
      bool accepted = false;
      for (int pass = 0; pass < 2 && !accepted; ++pass) {
        if (pass == 1) d_ = -g_;  // the GN direction failed: steepest descent
        double alpha = 1.0;
        for (int ls = 0; ls < 40; ++ls, alpha *= 0.5) {
          trial_ = (z + alpha * d_).cwiseMax(lo).cwiseMin(hi);
          const double decrease_model = g_.dot(z - trial_);
          const double f_trial = nlp.Cost(trial_.data(), nullptr);
          if (std::isfinite(f_trial) && f_trial <= f - 1e-4 * decrease_model && decrease_model > 0) {
            accepted = true;
            break;
          }
        }
      }
      if (!accepted) {  // no decrease along either direction: as stationary as rounding allows
        result->status = MpcSolveStatus::kSolved;
        result->message = "no further decrease (rounding level)";
        return;
      }
      const double step = (trial_ - z).lpNorm<Eigen::Infinity>();
      const double f_old = f;
      z = trial_;
      f = eval(z);
      mu = std::max(1e-9, mu * 0.3);
      if (step <= 1e-12 || f_old - f <= budget.tolerance * 1e-3 * (1.0 + f)) {
        result->iterations = it + 1;
        result->status = MpcSolveStatus::kSolved;
        result->message = "relative decrease below tolerance";
        return;
      }
    }
  }

  std::set<std::int64_t> fail_, nonfinite_, slow_, throw_;
  double fraction_;
  bool slow_reports_solved_;
  issmpc::Rng rng_;
  std::int64_t solves_ = 0;
  Eigen::VectorXd r_, g_, d_, trial_;
  Eigen::MatrixXd J_, H_;  // J_ is Jᵀ (nv × m), see eval
  std::vector<char> free_;
};

}  // namespace

ISSMPC_PLUGIN_ENTRY(registrar) {
  issmpc::PluginDescriptor descriptor;
  descriptor.name = "fault";
  descriptor.description =
      "TEST ONLY: projected Gauss-Newton MPC solver that fails, returns NaN/Inf, overruns its time budget or throws "
      "at chosen solves (robustness tests)";
  descriptor.options = Schema();
  registrar.Add<issmpc::MpcSolver, FaultSolver>(std::move(descriptor));
}
