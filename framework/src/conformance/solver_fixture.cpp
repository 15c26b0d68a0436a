// (e) The paper's MPC on the certified fixture LSTM (fixture.h) for the mpc_solver conformance checks:
// the problem, its tight reference optimum and the closed loop (solver_problems.h).
#include <Eigen/Cholesky>
#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <mutex>
#include <stdexcept>
#include <utility>

#include "fixture.h"
#include "solver_problems.h"

namespace issmpc::conformance {

double NormalizedPh(double ph) {
  Eigen::MatrixXd y(1, 1);
  y(0, 0) = ph;
  return FixtureModel().normalization.NormalizeY(y)(0, 0);
}

namespace {
MpcSettings PaperSettings(const RecurrentModel& m) {
  MpcSettings s;  // the paper's defaults
  const std::string problem = s.Complete(m);
  if (!problem.empty()) throw std::logic_error("the conformance fixture does not fit the MPC defaults: " + problem);
  return s;
}
ModelEquilibrium EquilibriumAt(const RecurrentModel& m, const MpcSettings& s, double ph) {
  return ComputeEquilibrium(m, Eigen::VectorXd::Constant(1, NormalizedPh(ph)), s.u_min, s.u_max);
}
}  // namespace

/// MpcProblem (single shooting on the LSTM, eqs. mpc:fist_mpc–mpc:costfunction) on the certified
/// fixture model, the paper's tuning (N = 10, Q = I, R = 5, u ∈ [−1, 1]; docs/paper-notes.md#mpc-paper-test),
/// steering from the equilibrium of one pH set-point to that of another. Its optimum has no closed
/// form: the reference is a tight solve, checked to be a KKT point (FixtureReference).
std::unique_ptr<MpcProblem> FixtureProblem(double from_ph, double to_ph) {
  const RecurrentModel& m = *FixtureModel().model;
  const MpcSettings s = PaperSettings(m);
  // The class's own terminal weight (the fixture LSTM's: the paper's P, with q = λ_max(I) = 1).
  const TerminalWeight w = ComputeModelTerminalWeight(m, s.Q, nullptr);
  auto p = std::make_unique<MpcProblem>(m, s, w);
  p->SetTarget(EquilibriumAt(m, s, to_ph));
  p->SetInitialState(EquilibriumAt(m, s, from_ph).chi);
  return p;
}

/// Bertsekas' projected Newton step with the exact Hessian on the free variables (an input at a bound
/// with the gradient pointing out of the box is held), Levenberg-shifted until it factors, and a
/// backtracking search along the projection arc that takes the first trial lowering f. It runs until
/// no trial lowers f: the floor of double precision, tighter than any solver's tolerance test.
Eigen::VectorXd ReferenceMinimiser(MpcNlp& nlp, const Eigen::VectorXd& z0, int* iterations) {
  const Eigen::VectorXd& lo = nlp.lower();
  const Eigen::VectorXd& hi = nlp.upper();
  const Eigen::Index n = z0.size();
  Eigen::VectorXd z = z0.cwiseMax(lo).cwiseMin(hi), g(n), d(n), trial(n);
  Eigen::MatrixXd H(n, n);
  double f = nlp.Cost(z.data(), g.data());
  *iterations = 0;
  for (; *iterations < 500; ++*iterations) {
    nlp.Hessian(z.data(), H.data());  // symmetric: row-major = column-major
    Eigen::MatrixXd reduced = H;
    d = -g;
    for (Eigen::Index i = 0; i < n; ++i) {
      const bool held = lo[i] == hi[i] || (z[i] <= lo[i] && g[i] > 0) || (z[i] >= hi[i] && g[i] < 0);
      if (!held) continue;
      reduced.row(i).setZero();
      reduced.col(i).setZero();
      reduced(i, i) = 1;
      d[i] = 0;
    }
    const double scale = 1 + H.diagonal().cwiseAbs().maxCoeff();
    Eigen::LLT<Eigen::MatrixXd> llt(reduced);
    for (double shift = 1e-12 * scale; llt.info() != Eigen::Success && shift < 1e12 * scale; shift *= 10) {
      llt.compute(reduced + shift * Eigen::MatrixXd::Identity(n, n));
    }
    if (llt.info() == Eigen::Success) d = llt.solve(d);
    bool lowered = false;
    for (double alpha = 1; alpha > 1e-12 && !lowered; alpha *= 0.5) {
      trial = (z + alpha * d).cwiseMax(lo).cwiseMin(hi);
      const double f_trial = nlp.Cost(trial.data(), nullptr);
      lowered = f_trial < f;
    }
    if (!lowered) break;
    z = trial;
    f = nlp.Cost(z.data(), g.data());
  }
  return z;
}

const MpcReference& FixtureReference(double from_ph, double to_ph) {
  static std::mutex mutex;
  static std::map<std::pair<double, double>, MpcReference> cache;
  const std::lock_guard<std::mutex> lock(mutex);
  auto it = cache.find({from_ph, to_ph});
  if (it != cache.end()) return it->second;
  MpcReference ref;
  auto p = FixtureProblem(from_ph, to_ph);
  const RecurrentModel& m = *FixtureModel().model;
  const MpcSettings s = PaperSettings(m);
  ref.u_bar_plan = Eigen::VectorXd::Constant(p->num_variables(), EquilibriumAt(m, s, to_ph).u[0]);
  int iterations = 0;
  ref.z = ReferenceMinimiser(*p, ref.u_bar_plan, &iterations);
  ref.f = p->Cost(ref.z.data(), nullptr);
  ref.kkt = KktResidual(*p, ref.z);
  ref.by = "the conformance reference (projected Newton, exact Hessian, " + std::to_string(iterations) + " iterations)";
  return cache[{from_ph, to_ph}] = ref;
}

/// The paper's set-point sequence after the start at pH 7 (docs/paper-notes.md#mpc-paper-test: 8, 6.5,
/// 6, 7.5), `steps` samples each, the LSTM itself as the plant (χ(k+1) = f(χ(k), u(k)), so the state is
/// known exactly). Every solve is warm-started by the controller from the shifted previous plan.
ClosedLoopStats ClosedLoop(MpcSolver& solver, const MpcSolverBudget& budget, int steps) {
  const RecurrentModel& m = *FixtureModel().model;
  MpcController controller(m, MpcSettings{}, &solver, budget);
  const MpcSettings s = PaperSettings(m);
  Eigen::VectorXd chi = EquilibriumAt(m, s, 7.0).chi;
  ClosedLoopStats stats;
  MpcStepRecord record;
  for (const double ph : {8.0, 6.5, 6.0, 7.5}) {
    controller.SetSetpoint(Eigen::VectorXd::Constant(1, NormalizedPh(ph)));
    for (int k = 0; k < steps; ++k) {
      controller.Step(chi, &record);
      ++stats.solves;
      stats.iterations += record.iterations;
      stats.iterations_per_solve.push_back(record.iterations);
      stats.solve_times_s.push_back(record.solve_time_s);
      stats.sum_objective += record.objective;
      if (record.fallback) {
        ++stats.fallbacks;
        if (stats.first_failure.empty()) stats.first_failure = ToString(record.status) + (": " + record.message);
      }
      m.Step(chi, record.u, chi);
    }
  }
  return stats;
}

}  // namespace issmpc::conformance
