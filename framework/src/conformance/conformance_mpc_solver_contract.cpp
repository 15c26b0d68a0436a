// The mpc_solver contract checks (docs/writing-a-plugin.md, "Conformance"): invalid starts, warm
// starts, budgets, failures of the NLP, reuse, the closed loop on the fixture, and the allocation claim.
#include <functional>
#include <limits>
#include <memory>
#include <stdexcept>

#include "issmpc/text.h"
#include "solver_checks.h"

namespace issmpc::conformance {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

/// Solve must not throw; a throw is recorded.
void SolveNoThrow(MpcSolver& solver, MpcNlp& nlp, const Eigen::VectorXd& z0, MpcSolveResult* r, CheckContext* ctx) {
  try {
    solver.Solve(nlp, z0, Roomy(), r);
  } catch (const std::exception& e) {
    ctx->Expect(false, std::string("Solve threw (it never may for a solver failure): ") + e.what());
  }
}

bool Contains(const std::string& text, const std::string& part) { return text.find(part) != std::string::npos; }

void WrongSizeStart(MpcSolver& solver, const CheckTarget&, CheckContext* ctx) {
  auto nlp = ConvexInterior();
  MpcSolveResult r;
  SolveNoThrow(solver, *nlp, Eigen::VectorXd::Zero(2), &r, ctx);
  ctx->Expect(r.status == MpcSolveStatus::kInvalidInput, "expected invalid_input, got " + Outcome(r));
  ctx->Expect(Contains(r.message, "2 entries") && Contains(r.message, "3 variables"),
              "the message should name both sizes (2 entries, 3 variables): " + r.message);
  ctx->Expect(nlp->calls == 0, "nothing may be evaluated for an invalid input");
  ctx->Expect(!r.usable(), "an invalid input is not usable");
}

void NonFiniteStart(MpcSolver& solver, const CheckTarget&, CheckContext* ctx) {
  auto nlp = ConvexInterior();
  MpcSolveResult r;
  SolveNoThrow(solver, *nlp, Vec({0, kNaN, 0}), &r, ctx);
  ctx->Expect(r.status == MpcSolveStatus::kInvalidInput, "expected invalid_input, got " + Outcome(r));
  ctx->Expect(Contains(r.message, "entry 1") && Contains(r.message, "not finite"),
              "the message should say entry 1 is not finite: " + r.message);
  ctx->Expect(nlp->calls == 0, "nothing may be evaluated for an invalid input");
}

void WarmStartAtOptimum(MpcSolver& solver, const CheckTarget&, CheckContext* ctx) {
  // Interior and active-bound optima: a plan that is already optimal must be confirmed quickly.
  // NLopt counts gradient evaluations, the others iterations; 5 leaves room for Ipopt's barrier
  // parameter to be driven down from mu_init.
  constexpr int kMaxIterations = 5;
  auto interior = ConvexInterior();
  auto coupled = ConvexCoupledActive();
  auto saturated = LinearMpcSaturated();
  const struct {
    const char* name;
    SumOfSquaresNlp* nlp;
    Eigen::VectorXd z_star;
  } cases[] = {{"interior", interior.get(), Vec({0.3, -0.2, 0.5})},
               {"coupled active bound", coupled.get(), Vec({1, 0, 0.2})},
               {"saturated MPC", saturated.get(), Eigen::VectorXd::Ones(LinearMpc::kN)}};
  std::vector<std::string> counts;
  for (const auto& c : cases) {
    const MpcSolveResult r = RunSolve(solver, *c.nlp, c.z_star, Roomy(), ctx);
    counts.push_back(std::string(c.name) + " " + std::to_string(r.iterations));
    ctx->Expect(r.usable(), std::string(c.name) + ": not usable: " + Outcome(r));
    ctx->Expect(r.iterations <= kMaxIterations, std::string(c.name) + ": " + std::to_string(r.iterations) +
                                                    " iterations > " + std::to_string(kMaxIterations) + " (" +
                                                    r.message + ")");
    ExpectNear(r.z, c.z_star, kZTol, c.name, ctx);
  }
  ctx->Note("iterations: " + Join(counts));
}

MpcSolverBudget OneIteration() {
  MpcSolverBudget budget = Roomy();
  budget.max_iterations = 1;
  return budget;
}

void OneIterationBudget(MpcSolver& solver, const CheckTarget&, CheckContext* ctx) {
  auto nlp = RosenbrockInterior();
  const MpcSolveResult r = RunSolve(solver, *nlp, Vec({-1.2, 1}), OneIteration(), ctx);
  // One iteration cannot reach (1, 1) from (−1.2, 1).
  ctx->Expect(r.status == MpcSolveStatus::kIterationLimit, "expected iteration_limit, got " + Outcome(r));
  ctx->Expect(r.iterations <= 1, std::to_string(r.iterations) + " iterations on a budget of 1");
}

void OneIterationAtOptimum(MpcSolver& solver, const CheckTarget&, CheckContext* ctx) {
  auto nlp = ConvexInterior();
  const MpcSolveResult r = RunSolve(solver, *nlp, Vec({0.3, -0.2, 0.5}), OneIteration(), ctx);
  ctx->Expect(r.status == MpcSolveStatus::kSolved || r.status == MpcSolveStatus::kAcceptable ||
                  r.status == MpcSolveStatus::kIterationLimit,
              "expected solved, acceptable or iteration_limit, got " + Outcome(r));
  ExpectNear(r.z, Vec({0.3, -0.2, 0.5}), 1e-4, "one step from the optimum", ctx);
}

void MicrosecondTimeLimit(MpcSolver& solver, const CheckTarget&, CheckContext* ctx) {
  auto nlp = LinearMpcInterior();
  MpcSolverBudget budget = Roomy();
  budget.max_time_s = 1e-6;
  const MpcSolveResult r = RunSolve(solver, *nlp, Eigen::VectorXd::Zero(LinearMpc::kN), budget, ctx);
  ctx->Note(std::string(ToString(r.status)) + " after " + std::to_string(r.iterations) + " iterations, " +
            Num(1e3 * r.solve_time_s, 3) + " ms");
  ctx->Expect(r.status == MpcSolveStatus::kTimeLimit || r.usable(), "expected time_limit or usable, got " + Outcome(r));
  if (r.usable()) ExpectNear(r.z, AffineLeastSquaresMinimiser(*nlp), kZTol, "a usable point must be the optimum", ctx);
}

void ExceptionFromTheNlp(MpcSolver& solver, const CheckTarget&, CheckContext* ctx) {
  ThrowingNlp nlp(2);
  MpcSolveResult r;
  // Solve()'s own re-evaluation of f throws too; the solver's exception is the one reported.
  SolveNoThrow(solver, nlp, Eigen::VectorXd::Zero(3), &r, ctx);
  ctx->Expect(r.status == MpcSolveStatus::kFailed, "expected failed, got " + Outcome(r));
  ctx->Expect(Contains(r.message, "model evaluation failed on purpose"),
              "the message should carry the NLP's exception: " + r.message);
  ctx->Expect(r.z.allFinite(), "the final point is not finite");
}

void NonFiniteCost(MpcSolver& solver, const CheckTarget&, CheckContext* ctx) {
  NanNlp nlp;
  MpcSolveResult r;
  SolveNoThrow(solver, nlp, Eigen::VectorXd::Zero(3), &r, ctx);
  ctx->Note("f = NaN: " + Outcome(r));
  ctx->Expect(!r.usable(), "f = NaN everywhere, yet usable: " + Outcome(r));
  ctx->Expect(r.z.allFinite(), "the final point is not finite");
}

void ReusedInstance(MpcSolver& solver, const CheckTarget&, CheckContext* ctx) {
  // One plugin instance solves different problems (sizes 3, 2, 10) in turn; repeating a solve gives
  // the same point bit for bit (the instance keeps no state that changes the answer).
  auto a = ConvexCoupledActive();
  auto c = RosenbrockActive();
  auto d = LinearMpcSaturated();
  const MpcSolveResult first = RunSolve(solver, *a, Eigen::VectorXd::Zero(3), Roomy(), ctx);
  RunSolve(solver, *c, Vec({-1.2, 1}), Roomy(), ctx);
  RunSolve(solver, *d, Eigen::VectorXd::Zero(LinearMpc::kN), Roomy(), ctx);
  const MpcSolveResult again = RunSolve(solver, *a, Eigen::VectorXd::Zero(3), Roomy(), ctx);
  ctx->Expect(first.status == again.status, "status " + Outcome(first) + ", then " + Outcome(again));
  ctx->Expect(first.iterations == again.iterations,
              std::to_string(first.iterations) + " iterations, then " + std::to_string(again.iterations));
  ctx->Expect(first.z == again.z, "z = " + VecText(first.z) + ", then " + VecText(again.z));
}

void ClosedLoopWarmStarts(MpcSolver& solver, const CheckTarget&, CheckContext* ctx) {
  // 4 set-point changes × 8 steps on the paper's MPC: each solve from the controller's shifted plan
  // must be usable (no fallback) with the scenario's default budget (time raised for loaded machines).
  MpcSolverBudget budget;
  budget.max_time_s = 10;
  const ClosedLoopStats st = ClosedLoop(solver, budget, 8);
  ctx->Expect(st.fallbacks == 0, std::to_string(st.fallbacks) + " of " + std::to_string(st.solves) +
                                     " solves fell back; the first: " + st.first_failure);
  ctx->Note(std::to_string(st.solves) + " solves, median " + Num(Median(st.iterations_per_solve), 3) +
            " iterations, median " + Num(1e3 * Median(st.solve_times_s), 3) + " ms per solve");
}

/// Heap allocations of f through the target's counter; false (and the check skipped) when there is none.
bool CountAllocations(const CheckTarget& target, const std::function<void()>& f, long* count, CheckContext* ctx) {
  *count = target.count_allocations ? target.count_allocations(f) : -1;
  if (*count >= 0) return true;
  ctx->Skip(target.count_allocations ? "the allocation counter is not available in this build (sanitizers)"
                                     : "no allocation counter installed (CheckTarget::count_allocations)");
  return false;
}

void AllocationFree(MpcSolver& solver, const CheckTarget& target, CheckContext* ctx) {
  // A solver claiming it sizes its work arrays on the first solve of a size; a later solve of the
  // same size (here the LSTM MPC of the fixture, a set-point step 6 -> 8 pH with active bounds, and
  // the saturated linear MPC, whose own evaluations allocate nothing) allocates nothing.
  if (target.descriptor == nullptr || !target.descriptor->allocation_free_after_first_solve) {
    ctx->Skip("the plugin does not claim it (PluginDescriptor::allocation_free_after_first_solve)");
    return;
  }
  std::unique_ptr<MpcNlp> lstm(FixtureProblem(6.0, 8.0));
  std::unique_ptr<MpcNlp> linear(LinearMpcSaturated());
  const Eigen::VectorXd z_lstm = FixtureReference(6.0, 8.0).u_bar_plan, z_linear = Eigen::VectorXd::Zero(10);
  const MpcSolverBudget budget;
  MpcSolveResult r;
  solver.Solve(*lstm, z_lstm, budget, &r);
  if (!ctx->Expect(r.usable(), "the first solve is not usable: " + Outcome(r))) return;
  long allocations = 0;
  if (!CountAllocations(
          target, [&] { solver.Solve(*lstm, z_lstm, budget, &r); }, &allocations, ctx))
    return;
  ctx->Expect(allocations == 0,
              "the second solve of the fixture MPC allocated " + std::to_string(allocations) + " times");
  ctx->Expect(r.usable(), "the second solve is not usable: " + Outcome(r));
  ctx->Expect(r.iterations >= 1, "the second solve made no iteration");
  solver.Solve(*linear, z_linear, budget, &r);
  CountAllocations(
      target, [&] { solver.Solve(*linear, z_linear, budget, &r); }, &allocations, ctx);
  ctx->Expect(allocations == 0,
              "the second solve of the linear MPC allocated " + std::to_string(allocations) + " times");
  ctx->Expect(r.usable(), "the linear MPC's solve is not usable: " + Outcome(r));
}

}  // namespace

std::vector<ConformanceCheck> MpcSolverContractChecks() {
  std::vector<ConformanceCheck> checks = {
      SolverCheck("wrong_size_start_is_invalid_input",
                  "a start of the wrong size is invalid_input, named, and nothing is evaluated", WrongSizeStart),
      SolverCheck("non_finite_start_is_invalid_input", "a start with a NaN is invalid_input, naming the entry",
                  NonFiniteStart),
      SolverCheck("warm_start_at_optimum_converges_in_few_iterations",
                  "a start at the optimum (interior, active bound, saturated) is confirmed in <= 5 iterations",
                  WarmStartAtOptimum),
      SolverCheck("one_iteration_budget_is_iteration_limit",
                  "max_iterations = 1 on Rosenbrock from (-1.2, 1) stops with iteration_limit", OneIterationBudget),
      SolverCheck("one_iteration_budget_at_the_optimum_is_solved_or_iteration_limit",
                  "max_iterations = 1 at the optimum: solved, acceptable or iteration_limit, still at the optimum",
                  OneIterationAtOptimum),
      SolverCheck("microsecond_time_limit_is_handled", "max_time_s = 1e-6: time_limit, or usable only at the optimum",
                  MicrosecondTimeLimit),
      SolverCheck("exception_from_the_nlp_is_failed_with_its_message",
                  "an exception thrown by the NLP is status failed with the exception's message", ExceptionFromTheNlp),
      SolverCheck("non_finite_cost_is_not_usable", "f = NaN everywhere is never usable, and z stays finite",
                  NonFiniteCost),
      SolverCheck("reused_instance_is_deterministic",
                  "one instance solving problems of sizes 3, 2, 10 in turn repeats a solve bit for bit",
                  ReusedInstance),
      SolverCheck("fixture_closed_loop_warm_starts_are_usable",
                  "32 closed-loop steps of the paper's MPC, warm-started by the controller: no fallback",
                  ClosedLoopWarmStarts),
      SolverCheck("allocation_free_after_first_solve",
                  "where the plugin claims it: a second solve of the same size makes no heap allocation",
                  AllocationFree),
  };
  return checks;
}

}  // namespace issmpc::conformance
