#pragma once
// Helpers of the mpc_solver conformance checks (conformance_mpc_solver*.cpp), internal to the layer.
#include <functional>
#include <string>
#include <vector>

#include "issmpc/conformance.h"
#include "solver_problems.h"

namespace issmpc::conformance {

/// A check run on a fresh solver made by the target.
using SolverCheckBody = std::function<void(MpcSolver& solver, const CheckTarget& target, CheckContext* ctx)>;
ConformanceCheck SolverCheck(std::string name, std::string description, SolverCheckBody body);

/// Solves from z0 and checks the seam's promises that hold for every outcome: Solve does not throw,
/// the final point has the NLP's size, is finite and within the bounds, every evaluation is counted,
/// iterations and time are not negative, and the outcome carries a message.
MpcSolveResult RunSolve(MpcSolver& solver, CountedNlp& nlp, const Eigen::VectorXd& z0, const MpcSolverBudget& budget,
                        CheckContext* ctx);

/// RunSolve with Roomy(), then the optimum: usable, ‖z − z*‖∞ ≤ z_tol, |f − f*| ≤ f_tol, and the
/// objective is the NLP's own f at the returned point.
void ExpectOptimum(MpcSolver& solver, CountedNlp& nlp, const Eigen::VectorXd& z0, const Eigen::VectorXd& z_star,
                   double f_star, double z_tol, double f_tol, CheckContext* ctx);

/// "status: message" of a result.
std::string Outcome(const MpcSolveResult& r);
/// A vector as "(a, b, c)" with 7 significant digits.
std::string VecText(const Eigen::VectorXd& v);
/// "‖z − z*‖∞ = e" and whether it is within tol (records a failure naming both points if not).
bool ExpectNear(const Eigen::VectorXd& z, const Eigen::VectorXd& z_star, double tol, const std::string& what,
                CheckContext* ctx);

// Tolerances: the convex problems are well conditioned (eigenvalues of MᵀM in [1, 4]), so a solver
// that converged to 1e-10 is within 1e-6 of z*; Rosenbrock's valley is ill-conditioned (condition
// number ~2500 at (1, 1)), hence 1e-5 there.
constexpr double kZTol = 1e-6, kFTol = 1e-8, kZTolRosenbrock = 1e-5;

/// The optimum checks: the problems with known optima and the fixture MPC (conformance_mpc_solver.cpp).
std::vector<ConformanceCheck> MpcSolverOptimumChecks();
/// Starts, budgets, failures, reuse, closed loop and allocation (conformance_mpc_solver_contract.cpp).
std::vector<ConformanceCheck> MpcSolverContractChecks();

}  // namespace issmpc::conformance
