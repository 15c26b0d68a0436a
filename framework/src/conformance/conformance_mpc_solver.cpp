// The mpc_solver conformance checks (docs/writing-a-plugin.md, "Conformance"), after Drake's
// optimization_examples: every solver solves the same problems with KNOWN optima (solver_problems.cpp)
// through the seam MpcSolver::Solve, then the paper's MPC on the certified fixture LSTM against a
// KKT-checked tight reference; the contract checks (starts, budgets, failures, reuse, closed loop,
// allocation) are in conformance_mpc_solver_contract.cpp.
#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

#include "checks.h"
#include "issmpc/text.h"
#include "solver_checks.h"

namespace issmpc::conformance {

ConformanceCheck SolverCheck(std::string name, std::string description, SolverCheckBody body) {
  ConformanceCheck c;
  c.name = std::move(name);
  c.description = std::move(description);
  c.run = [body = std::move(body)](const CheckTarget& target, CheckContext* ctx) {
    std::unique_ptr<MpcSolver> solver = target.Make<MpcSolver>();
    if (!ctx->Expect(solver != nullptr, "the plugin's factory returned no object")) return;
    body(*solver, target, ctx);
  };
  return c;
}

std::string Outcome(const MpcSolveResult& r) { return std::string(ToString(r.status)) + ": " + r.message; }

std::string VecText(const Eigen::VectorXd& v) {
  std::vector<std::string> items;
  for (Eigen::Index i = 0; i < v.size(); ++i) items.push_back(Num(v[i], 7));
  return "(" + Join(items) + ")";
}

bool ExpectNear(const Eigen::VectorXd& z, const Eigen::VectorXd& z_star, double tol, const std::string& what,
                CheckContext* ctx) {
  if (z.size() != z_star.size()) return ctx->Expect(false, what + ": z has " + std::to_string(z.size()) + " entries");
  const double err = (z - z_star).lpNorm<Eigen::Infinity>();
  return ctx->Expect(err <= tol, what + ": ‖z − z*‖∞ = " + Num(err, 3) + " > " + Num(tol) + " (z = " + VecText(z) +
                                     ", expected " + VecText(z_star) + ")");
}

MpcSolveResult RunSolve(MpcSolver& solver, CountedNlp& nlp, const Eigen::VectorXd& z0, const MpcSolverBudget& budget,
                        CheckContext* ctx) {
  MpcSolveResult r;
  nlp.calls = 0;
  try {
    solver.Solve(nlp, z0, budget, &r);
  } catch (const std::exception& e) {
    ctx->Expect(false, std::string("Solve threw (it never may for a solver failure): ") + e.what());
  }
  const int n = nlp.num_variables();
  ctx->Expect(r.z.size() == n, "the final point has " + std::to_string(r.z.size()) + " entries, the NLP " +
                                   std::to_string(n) + " variables (" + Outcome(r) + ")");
  ctx->Expect(r.z.allFinite(), "the final point is not finite (" + Outcome(r) + ")");
  if (r.z.size() == n) {
    ctx->Expect((r.z.array() >= nlp.lower().array()).all() && (r.z.array() <= nlp.upper().array()).all(),
                "final point outside the bounds: " + VecText(r.z));
  }
  // Every evaluation the solver made is counted (a Gauss–Newton Hessian is one residual
  // evaluation); Solve() adds one Cost() for the objective.
  ctx->Expect(r.cost_evaluations + 1 == nlp.calls, "cost_evaluations = " + std::to_string(r.cost_evaluations) +
                                                       ", but the NLP saw " + std::to_string(nlp.calls) +
                                                       " calls (Solve adds one for the objective)");
  ctx->Expect(r.iterations >= 0, "negative iterations " + std::to_string(r.iterations));
  ctx->Expect(r.solve_time_s >= 0.0, "negative solve_time_s " + Num(r.solve_time_s));
  ctx->Expect(!r.message.empty(),
              "every outcome carries a message; this one (" + std::string(ToString(r.status)) + ") has none");
  return r;
}

void ExpectOptimum(MpcSolver& solver, CountedNlp& nlp, const Eigen::VectorXd& z0, const Eigen::VectorXd& z_star,
                   double f_star, double z_tol, double f_tol, CheckContext* ctx) {
  const MpcSolveResult r = RunSolve(solver, nlp, z0, Roomy(), ctx);
  ctx->Expect(r.usable(), "not usable: " + Outcome(r));
  ExpectNear(r.z, z_star, z_tol, std::string("not the optimum (") + ToString(r.status) + ")", ctx);
  ctx->Expect(std::abs(r.objective - f_star) <= f_tol,
              "f = " + Num(r.objective, 12) + ", expected " + Num(f_star, 12) + " ± " + Num(f_tol));
  // The objective is the NLP's own f at the returned point (to 4 ulps, as EXPECT_DOUBLE_EQ).
  if (r.z.size() != nlp.num_variables()) return;
  const double f = nlp.Cost(r.z.data(), nullptr);
  ctx->Expect(std::abs(r.objective - f) <= 4 * std::numeric_limits<double>::epsilon() * std::max(std::abs(f), 1e-300),
              "objective " + Num(r.objective, 17) + " is not f(z) = " + Num(f, 17));
  ctx->Note("‖z − z*‖∞ = " + Num((r.z - z_star).lpNorm<Eigen::Infinity>(), 2) + ", iterations " +
            std::to_string(r.iterations));
}

namespace {

/// A known-optimum check: the problem made by `make`, solved from z0 with Roomy().
template <class Make>
ConformanceCheck OptimumCheck(std::string name, std::string description, Make make, Eigen::VectorXd z0,
                              Eigen::VectorXd z_star, double f_star, double z_tol) {
  return SolverCheck(std::move(name), std::move(description),
                     [=](MpcSolver& solver, const CheckTarget&, CheckContext* ctx) {
                       auto nlp = make();
                       ExpectOptimum(solver, *nlp, z0, z_star, f_star, z_tol, kFTol, ctx);
                     });
}

/// (d) the MPC-shaped problems: z* computed (interior: by QR, checked interior) or derived (saturated).
void MpcShaped(bool saturated, MpcSolver& solver, CheckContext* ctx) {
  auto nlp = saturated ? LinearMpcSaturated() : LinearMpcInterior();
  const Eigen::VectorXd z_star = saturated ? Eigen::VectorXd::Ones(LinearMpc::kN) : AffineLeastSquaresMinimiser(*nlp);
  if (!ctx->Expect(saturated || z_star.lpNorm<Eigen::Infinity>() < 0.99,
                   "the reference must be interior: " + VecText(z_star))) {
    return;
  }
  const double f_star = nlp->Cost(z_star.data(), nullptr);
  ExpectOptimum(solver, *nlp, Eigen::VectorXd::Zero(LinearMpc::kN), z_star, f_star, kZTol, kFTol * (1 + f_star), ctx);
}

/// Solves the fixture MPC with the scenario's default budget (tolerance 1e-8) from the plan ū and
/// compares with the reference (FixtureReference); returns the number of active bounds of the reference.
int ExpectFixtureOptimum(MpcSolver& solver, double from_ph, double to_ph, double z_tol, double f_rel_tol,
                         CheckContext* ctx, bool gauss_newton_only = false) {
  const MpcReference& ref = FixtureReference(from_ph, to_ph);
  if (!ctx->Expect(ref.z.size() == 10, "no reference solve succeeded")) return -1;
  // The floor of a solve in double precision: a solver stopping on f (≈ 3..30, resolution ~1e-15)
  // leaves |∇f| ~ sqrt(λ·ε·f) ~ 1e-7 on the free inputs.
  ctx->Expect(ref.kkt < 1e-6, "the reference (" + ref.by + ") is not a KKT point: residual " + Num(ref.kkt, 3));
  auto p = FixtureProblem(from_ph, to_ph);
  ForwardingNlp nlp(*p, gauss_newton_only);
  MpcSolverBudget budget;
  budget.max_time_s = 10;  // room on a loaded machine; the default 200 iterations and 1e-8 stay
  const MpcSolveResult r = RunSolve(solver, nlp, ref.u_bar_plan, budget, ctx);
  ctx->Expect(r.usable(), "not usable: " + Outcome(r));
  ExpectNear(r.z, ref.z, z_tol, std::string("not the reference optimum (") + ToString(r.status) + ")", ctx);
  ctx->Expect(r.objective - ref.f <= f_rel_tol * (1 + ref.f),
              "f = " + Num(r.objective, 12) + " exceeds the reference " + Num(ref.f, 12));
  ctx->Expect(r.objective - ref.f >= -1e-12 * (1 + ref.f), "f = " + Num(r.objective, 15) + " below the reference " +
                                                               Num(ref.f, 15) + ": the reference is not the best");
  int active = 0;
  for (int i = 0; i < ref.z.size(); ++i) {
    if (ref.z[i] == p->lower()[i] || ref.z[i] == p->upper()[i]) ++active;
  }
  ctx->Note("pH " + Num(from_ph, 2) + " -> " + Num(to_ph, 2) + ": " + std::to_string(r.iterations) + " iterations, " +
            std::to_string(r.cost_evaluations) + " evaluations, f = " + Num(r.objective, 12) + " (reference " +
            Num(ref.f, 12) +
            "), ‖z − z_ref‖∞ = " + Num(r.z.size() == 10 ? (r.z - ref.z).lpNorm<Eigen::Infinity>() : -1, 2) + ", " +
            std::to_string(active) + " active bounds");
  return active;
}

void LinearConstraint(MpcSolver& solver, CheckContext* ctx) {
  auto nlp = ConvexLinearConstraint();
  const std::string refusal = solver.CheckConstraintSupport(nlp->num_constraints());
  if (refusal.empty()) {
    // An interior-point solver meets the constraint to its tolerance τ = 1e-8, and a violation of τ
    // lowers f by λτ = 1.2e-8 (the multiplier λ = 1.2): f within 1e-7 of f*.
    ExpectOptimum(solver, *nlp, Vec({0, 0, 0}), Vec({0.2, 0.2, 0}), 0.38, kZTol, 1e-7, ctx);
    return;
  }
  MpcSolveResult r;
  solver.Solve(*nlp, Vec({0, 0, 0}), Roomy(), &r);
  ctx->Expect(r.status == MpcSolveStatus::kInvalidInput && r.message == refusal,
              "a solver that takes no constraints must refuse the problem with invalid_input and its "
              "CheckConstraintSupport reason; got " +
                  std::string(ToString(r.status)) + ": " + r.message);
  ctx->Note("refused (no general constraints): " + refusal);
}

}  // namespace

std::vector<ConformanceCheck> MpcSolverOptimumChecks() {
  const Eigen::VectorXd zero3 = Eigen::VectorXd::Zero(3);
  return {
      OptimumCheck("convex_interior_optimum", "a convex quadratic with an interior optimum: z* = (0.3, -0.2, 0.5)",
                   ConvexInterior, zero3, Vec({0.3, -0.2, 0.5}), 0.08, kZTol),
      OptimumCheck("convex_active_bounds_separable_is_projection",
                   "a separable convex quadratic: the optimum is the projection (1, -0.4, -1) of the unconstrained one",
                   ConvexSeparableActive, zero3, Vec({1, -0.4, -1}), 2.52, kZTol),
      OptimumCheck("convex_active_bound_coupled",
                   "a coupled convex quadratic with one active bound: z* = (1, 0, 0.2), not the projection",
                   ConvexCoupledActive, zero3, Vec({1, 0, 0.2}), 0.48, kZTol),
      OptimumCheck("fixed_variable", "a variable with equal bounds stays fixed: z* = (0.2, 0, 0)", ConvexFixedVariable,
                   Vec({0.5, 0.5, 0.7}), Vec({0.2, 0, 0}), 0.48, kZTol),
      OptimumCheck("rosenbrock_interior_optimum", "Rosenbrock from (-1.2, 1): z* = (1, 1), f* = 0", RosenbrockInterior,
                   Vec({-1.2, 1}), Vec({1, 1}), 0.0, kZTolRosenbrock),
      OptimumCheck("rosenbrock_active_bound", "Rosenbrock with z1 <= 0.5: z* = (0.5, 0.25), f* = 0.25",
                   RosenbrockActive, Vec({-1.2, 1}), Vec({0.5, 0.25}), 0.25, kZTolRosenbrock),
      SolverCheck("mpc_shaped_interior", "a linear MPC (N = 10) with an interior optimum, computed by QR",
                  [](MpcSolver& s, const CheckTarget&, CheckContext* ctx) { MpcShaped(false, s, ctx); }),
      SolverCheck("mpc_shaped_saturated", "a linear MPC (N = 10) whose optimum saturates every input: U* = 1",
                  [](MpcSolver& s, const CheckTarget&, CheckContext* ctx) { MpcShaped(true, s, ctx); }),
      SolverCheck("fixture_mpc_set_point_inside_the_range",
                  "the paper's MPC on the certified pH LSTM, pH 7 -> 7.5: the reference optimum, no input saturated",
                  [](MpcSolver& s, const CheckTarget&, CheckContext* ctx) {
                    const int active = ExpectFixtureOptimum(s, 7.0, 7.5, 1e-4, 1e-8, ctx);
                    ctx->Expect(active <= 0, "this set-point change should not saturate the input");
                  }),
      SolverCheck("fixture_mpc_set_point_needing_saturation",
                  "the paper's MPC on the certified pH LSTM, pH 6 -> 8: the reference optimum, with saturation",
                  [](MpcSolver& s, const CheckTarget&, CheckContext* ctx) {
                    const int active = ExpectFixtureOptimum(s, 6.0, 8.0, 1e-4, 1e-8, ctx);
                    ctx->Expect(active >= 1, "this set-point change should saturate the input");
                  }),
      SolverCheck("gauss_newton_only_fixture_mpc",
                  "the fixture MPC pH 6 -> 8 declared Gauss-Newton only (has_exact_hessian false, Hessian throws): "
                  "with its default options the plugin never asks for the Hessian and reaches the reference",
                  [](MpcSolver& s, const CheckTarget&, CheckContext* ctx) {
                    if (!s.CheckHessianSupport(false).empty()) {
                      ctx->Skip("configured for the exact Hessian: " + s.CheckHessianSupport(false));
                      return;
                    }
                    ExpectFixtureOptimum(s, 6.0, 8.0, 1e-4, 1e-8, ctx, true);
                  }),
      SolverCheck(
          "linear_constraint_active",
          "a convex quadratic with a general constraint z1 + z2 <= 0.4 that is active: z* = (0.2, 0.2, 0), f* = "
          "0.38 (a solver that takes no constraints must refuse it with invalid_input and its reason)",
          [](MpcSolver& s, const CheckTarget&, CheckContext* ctx) { LinearConstraint(s, ctx); }),
      OptimumCheck("start_outside_bounds_is_projected",
                   "a start outside the box is projected: problem (a) from (5, -7, 3)", ConvexInterior, Vec({5, -7, 3}),
                   Vec({0.3, -0.2, 0.5}), 0.08, kZTol),
  };
}

std::vector<ConformanceCheck> MpcSolverChecks() {
  std::vector<ConformanceCheck> checks = MpcSolverOptimumChecks();
  for (ConformanceCheck& c : MpcSolverContractChecks()) checks.push_back(std::move(c));
  return checks;
}

}  // namespace issmpc::conformance
