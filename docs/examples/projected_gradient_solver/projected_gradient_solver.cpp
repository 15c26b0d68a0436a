// projected_gradient: an out-of-tree mpc_solver plugin, the solver walk-through of
// docs/writing-a-plugin.md. It solves the MPC's bound-constrained NLP (issmpc/mpc.h: min f(z) over
// lower ≤ z ≤ upper) by the spectral projected gradient method (Birgin, Martínez & Raydan, "Nonmonotone
// spectral projected gradient methods on convex sets", SIAM J. Optim. 10(4), 2000), written for
// clarity rather than speed. One iteration at z, with g = ∇f(z) and the projection P onto the box:
//   1. d = P(z − λ g) − z, a feasible descent direction (λ: the spectral step of step 4);
//   2. Armijo backtracking along d: the first α = 1, ½, ¼, … with
//        f(z + α d) ≤ f_ref + σ α gᵀd,   f_ref = the largest f of the last `memory` iterates
//      (memory = 1 is the classical monotone Armijo rule); z + α d stays in the box (convexity);
//   3. stop when the projected gradient ‖P(z − g) − z‖∞ ≤ tolerance (1 + |f|);
//   4. λ = sᵀs / sᵀy with s = z⁺ − z, y = g⁺ − g (Barzilai–Borwein), kept in [1e-10, 1e10].
// The seam (MpcSolver::Solve) has already checked the inputs and projected the start; it counts the
// evaluations, times the solve, checks the final point and turns an exception into status kFailed.
//
// WRONG_SOLVED_EARLY and WRONG_OUT_OF_BOUNDS (see CMakeLists.txt) build deliberately wrong variants
// for the install test: `issmpc conformance` must fail them.
#include <Eigen/Core>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <deque>
#include <string>
#include <vector>

#include "issmpc/mpc.h"
#include "issmpc/options.h"
#include "issmpc/plugin.h"

namespace {

using issmpc::MpcNlp;
using issmpc::MpcSolverBudget;
using issmpc::MpcSolveResult;
using issmpc::MpcSolveStatus;
using issmpc::OptionSpec;

std::vector<OptionSpec> Schema() {
  return {
      OptionSpec::Double("armijo_sigma", 1e-4, "sufficient-decrease fraction sigma of the Armijo test", 0.0, 0.5,
                         /*lo_exclusive=*/true),
      OptionSpec::Int("memory", 10, "iterates whose largest f is the Armijo reference (1: monotone Armijo)", 1, 100),
      OptionSpec::Int("max_backtracks", 40, "step halvings tried per iteration before the line search gives up", 1,
                      100),
  };
}

class ProjectedGradientSolver final : public issmpc::MpcSolver {
 public:
  explicit ProjectedGradientSolver(const issmpc::Options& options)
      : sigma_(options.GetDouble("armijo_sigma")),
        memory_(static_cast<int>(options.GetInt("memory"))),
        max_backtracks_(static_cast<int>(options.GetInt("max_backtracks"))) {}

 private:
  /// P(z): the nearest point of the box.
  static Eigen::VectorXd Project(const MpcNlp& nlp, const Eigen::VectorXd& z) {
#ifdef WRONG_OUT_OF_BOUNDS
    (void)nlp;
    return z;  // the defect: no projection, the steps leave the box
#else
    return z.cwiseMax(nlp.lower()).cwiseMin(nlp.upper());
#endif
  }

  void DoSolve(MpcNlp& nlp, const MpcSolverBudget& budget, MpcSolveResult* result) override {
    const auto start = std::chrono::steady_clock::now();
    Eigen::VectorXd z = result->z;  // the start, already within the bounds
    Eigen::VectorXd g(z.size());
    double f = nlp.Cost(z.data(), g.data());
    std::deque<double> recent{f};  // the last `memory` values of f
    double lambda = 1.0;
    int iterations = 0;
    while (true) {
      if (!std::isfinite(f) || !g.allFinite()) {
        return Finish(z, iterations, MpcSolveStatus::kNumericalFailure, "f or its gradient is not finite", result);
      }
      const double projected_gradient = (Project(nlp, z - g) - z).lpNorm<Eigen::Infinity>();
      if (projected_gradient <= budget.tolerance * (1 + std::abs(f))) {
        return Finish(z, iterations, MpcSolveStatus::kSolved, "projected gradient below tolerance", result);
      }
#ifdef WRONG_SOLVED_EARLY
      if (iterations == 3) return Finish(z, iterations, MpcSolveStatus::kSolved, "converged (wrongly)", result);
#endif
      if (iterations >= budget.max_iterations) {
        return Finish(z, iterations, MpcSolveStatus::kIterationLimit, "max_iterations reached", result);
      }
      if (std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count() >= budget.max_time_s) {
        return Finish(z, iterations, MpcSolveStatus::kTimeLimit, "max_time_s reached", result);
      }
      // 1.–2. The direction and the Armijo search along it.
      const Eigen::VectorXd d = Project(nlp, z - lambda * g) - z;
      const double slope = g.dot(d);  // < 0: d is a descent direction
      const double f_ref = *std::max_element(recent.begin(), recent.end());
      double alpha = 1.0, f_trial = 0.0;
      Eigen::VectorXd z_trial;
      int backtracks = 0;
      for (;; ++backtracks, alpha *= 0.5) {
        if (backtracks > max_backtracks_) {
          return Finish(z, iterations, MpcSolveStatus::kNumericalFailure, "the Armijo search found no decrease",
                        result);
        }
        z_trial = z + alpha * d;
        f_trial = nlp.Cost(z_trial.data(), nullptr);
        if (std::isfinite(f_trial) && f_trial <= f_ref + sigma_ * alpha * slope) break;
      }
      // 4. The spectral step for the next iteration, from the gradient at the accepted point.
      Eigen::VectorXd g_trial(z.size());
      f = nlp.Cost(z_trial.data(), g_trial.data());
      const Eigen::VectorXd s = z_trial - z, y = g_trial - g;
      const double sy = s.dot(y);
      lambda = sy > 0 ? std::clamp(s.squaredNorm() / sy, 1e-10, 1e10) : 1e10;
      z = z_trial;
      g = g_trial;
      recent.push_back(f);
      if (static_cast<int>(recent.size()) > memory_) recent.pop_front();
      ++iterations;
    }
  }

  static void Finish(const Eigen::VectorXd& z, int iterations, MpcSolveStatus status, const std::string& why,
                     MpcSolveResult* result) {
    result->z = z;
    result->iterations = iterations;
    result->status = status;
    result->message = "projected gradient: " + why + " after " + std::to_string(iterations) + " iterations";
  }

  double sigma_;
  int memory_;
  int max_backtracks_;
};

}  // namespace

ISSMPC_PLUGIN_ENTRY(registrar) {
  issmpc::PluginDescriptor descriptor;
  descriptor.name = "projected_gradient";  // scenarios: control.pairs: [lstm_observer/projected_gradient]
  descriptor.description =
      "Spectral projected gradient with a nonmonotone Armijo search on the MPC's bound-constrained NLP "
      "(docs/writing-a-plugin.md)";
  descriptor.options = Schema();
  registrar.Add<issmpc::MpcSolver, ProjectedGradientSolver>(std::move(descriptor));
}
