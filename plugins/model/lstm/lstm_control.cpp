// The LSTM's MPC ingredients (lstm_control.h): the paper's terminal weight P on Δ (eq. mpc:P_matrix,
// docs/paper-notes.md#terminal-weight) and the framework's MPC helpers on the LSTM class itself.
#include "issmpc/lstm_control.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

#include <nlohmann/json.hpp>

#include "issmpc/certificate.h"
#include "issmpc/error.h"
#include "issmpc/model_lstm.h"
#include "issmpc/text.h"

namespace issmpc {
namespace {

double LargestEigenvalue(const Eigen::Matrix2d& s) {
  // Symmetric 2 × 2: (tr ± √((a − d)² + 4b²)) / 2.
  const double tr = s(0, 0) + s(1, 1), df = s(0, 0) - s(1, 1);
  return 0.5 * (tr + std::hypot(df, 2 * s(0, 1)));
}
double SmallestEigenvalue(const Eigen::Matrix2d& s) {
  const double tr = s(0, 0) + s(1, 1), df = s(0, 0) - s(1, 1);
  return 0.5 * (tr - std::hypot(df, 2 * s(0, 1)));
}

}  // namespace

// Why a diagonal P (docs/paper-notes.md#delta-nonsmooth). The terminal cost is ‖Δ‖²_P with Δ = [‖x − x̄‖, ‖ξ − ξ̄‖]ᵀ
// (eq. delta_X); the 2-norms are not differentiable where x = x̄ or ξ = ξ̄, which is exactly where a
// converging MPC drives the prediction. With P = diag(p₁, p₂),
//   ‖Δ‖²_P = p₁‖x − x̄‖² + p₂‖ξ − ξ̄‖²
// holds only squared norms: a smooth quadratic in χ, so the cost is an exact sum of squares with
// exact first and second derivatives everywhere. An off-diagonal p₁₂ would add 2p₁₂‖x − x̄‖‖ξ − ξ̄‖,
// non-smooth at the target. Diagonal P ≻ 0 also keeps V(Δ) = ‖Δ‖²_P monotone on the nonnegative
// orthant, which the stability proof uses with the elementwise bound Δ⁺ ≤ A_δ Δ (Thm 2). Nothing is
// lost: A_δ (Thm 2) is nonnegative and Schur, and such a matrix always admits a diagonal Lyapunov
// matrix; for 2 × 2 with a₁₂a₂₁ > 0, P = diag(1, a₁₂/a₂₁) makes P^{1/2} A_δ P^{−1/2} symmetric, so
// its norm is ρ(A_δ) < 1.
//
// The search. With P = p₁ diag(1, t), eq. (mpc:P_matrix) reads p₁ K(t) ≻ q I with
// K(t) = D_t − A_δᵀ D_t A_δ, D_t = diag(1, t), i.e. p₁ > q / g(t), g(t) = λ_min(K(t)). K is affine
// in t, so g is concave and {t : g(t) > 0} an interval; λ_max(P) = p₁ max(1, t), and
// φ(t) = max(1, t) / g(t) has convex sublevel sets there (quasi-convex): a golden-section search in
// log t finds its minimum. p₁ = (1 + 1e−6) q / g(t*) makes the inequality strict with
// λ_max(A_δᵀPA_δ − P + qI) = −1e−6 q.
namespace {

/// g(s) = λ_min(K(e^s)), K(t) = D_t − A_δᵀ D_t A_δ, D_t = diag(1, t): the search's concave margin.
struct DeltaMargin {
  const Eigen::Matrix2d& A;
  double operator()(double s) const {
    const Eigen::Matrix2d D = Eigen::Vector2d(1.0, std::exp(s)).asDiagonal();
    Eigen::Matrix2d k = D - A.transpose() * D * A;
    k(0, 1) = k(1, 0) = 0.5 * (k(0, 1) + k(1, 0));
    return SmallestEigenvalue(k);
  }
};

/// A feasible start s0 (g(s0) > 0): log(a₁₂/a₂₁) when it is one, else the best of a grid; InputError
/// when there is none.
double FeasibleStart(const Eigen::Matrix2d& A, const DeltaMargin& g, double rho) {
  double s0 = std::numeric_limits<double>::quiet_NaN();
  if (A(0, 1) * A(1, 0) > 0) s0 = std::log(A(0, 1) / A(1, 0));
  if (!(std::isfinite(s0) && g(s0) > 0)) {
    double best = 0;
    for (int k = 0; k <= 1200; ++k) {
      const double s = -60.0 + 0.1 * k;
      const double v = g(s) / std::max(1.0, std::exp(s));
      if (v > best) {
        best = v;
        s0 = s;
      }
    }
  }
  if (!(std::isfinite(s0) && g(s0) > 0)) {
    throw InputError("no diagonal P ≻ 0 with A_δᵀ P A_δ − P + q I ≺ 0 was found for A_δ = [[" + Num(A(0, 0)) + ", " +
                     Num(A(0, 1)) + "], [" + Num(A(1, 0)) + ", " + Num(A(1, 1)) + "]] (ρ = " + Num(rho) +
                     "); one exists when A_δ is nonnegative, as Thm 2's A_δ always is");
  }
  return s0;
}

/// The end of the feasible interval around s0 in direction `dir` by bisection (g concave in t, so
/// feasibility is an interval in s too); capped at |s − s0| ≤ 60.
double FeasibleEdge(const DeltaMargin& g, double s0, double dir) {
  double in = s0, out = s0 + dir * 60.0;
  if (g(out) > 0) return out;
  for (int k = 0; k < 100; ++k) {
    const double mid = 0.5 * (in + out);
    (g(mid) > 0 ? in : out) = mid;
  }
  return in;
}

/// The minimiser of the quasi-convex φ(s) = max(1, e^s) / g(s) on [a, b] by golden section.
double GoldenSectionMinimum(const DeltaMargin& g, double a, double b) {
  auto phi = [&](double s) {
    const double gs = g(s);
    return gs > 0 ? std::max(1.0, std::exp(s)) / gs : std::numeric_limits<double>::infinity();
  };
  const double inv_golden = 0.5 * (std::sqrt(5.0) - 1.0);
  double c = b - inv_golden * (b - a), d = a + inv_golden * (b - a);
  double fc = phi(c), fd = phi(d);
  for (int k = 0; k < 200 && b - a > 1e-12 * (1 + std::abs(a)); ++k) {
    if (fc <= fd) {
      b = d;
      d = c;
      fd = fc;
      c = b - inv_golden * (b - a);
      fc = phi(c);
    } else {
      a = c;
      c = d;
      fc = fd;
      d = a + inv_golden * (b - a);
      fd = phi(d);
    }
  }
  return fc <= fd ? c : d;
}

/// P = diag(p₁, p₁ t) with its decrease condition checked on the matrix actually returned.
DeltaTerminalWeight CheckedWeight(const Eigen::Matrix2d& A, double q, double p1, double t, double rho) {
  DeltaTerminalWeight w;
  w.q = q;
  w.P << p1, 0.0, 0.0, p1 * t;
  Eigen::Matrix2d M = A.transpose() * w.P * A - w.P + q * Eigen::Matrix2d::Identity();
  M(0, 1) = M(1, 0) = 0.5 * (M(0, 1) + M(1, 0));
  w.lyapunov_max_eigenvalue = LargestEigenvalue(M);
  if (!(w.P(0, 0) > 0 && w.P(1, 1) > 0 && w.P.allFinite() && w.lyapunov_max_eigenvalue < 0)) {
    throw InputError("the terminal weight failed its check: P = diag(" + Num(w.P(0, 0)) + ", " + Num(w.P(1, 1)) +
                     ") gives λ_max(A_δᵀ P A_δ − P + q I) = " + Num(w.lyapunov_max_eigenvalue) +
                     " for ρ(A_δ) = " + Num(rho) + " (too close to 1 for double precision?)");
  }
  return w;
}

}  // namespace

DeltaTerminalWeight ComputeTerminalWeight(const Eigen::Matrix2d& A, double q) {
  if (!A.allFinite()) throw std::invalid_argument("the terminal weight needs a finite A_δ");
  if (!(q > 0) || !std::isfinite(q)) {
    throw std::invalid_argument("the terminal weight needs q = λ_max(Q) > 0 and finite (Q ≻ 0), got q = " + Num(q));
  }
  const double rho = SpectralRadius2(A);
  if (!(rho < 1)) {
    throw InputError("the model is not δISS: ρ(A_δ) = " + Num(rho) +
                     " >= 1, so no P ≻ 0 satisfies A_δᵀ P A_δ − P + q I ≺ 0 (eq. mpc:P_matrix); the MPC needs a "
                     "model with ρ(A_δ) < 1 (Thm 2)");
  }
  const DeltaMargin g{A};
  const double s0 = FeasibleStart(A, g, rho);
  double s_best = GoldenSectionMinimum(g, FeasibleEdge(g, s0, -1.0), FeasibleEdge(g, s0, +1.0));
  if (!(g(s_best) > 0)) s_best = s0;
  return CheckedWeight(A, q, (1.0 + 1e-6) * q / g(s_best), std::exp(s_best), rho);
}

TerminalWeight DeltaTerminalWeight::OnState(int nx) const {
  TerminalWeight w;
  w.q = q;
  w.P_chi = Eigen::MatrixXd::Zero(2 * nx, 2 * nx);
  w.P_chi.diagonal().head(nx).setConstant(P(0, 0));
  w.P_chi.diagonal().tail(nx).setConstant(P(1, 1));
  w.kind = "lstm_delta_iss";
  w.description = "the paper's P of eq. mpc:P_matrix from A_delta (Thm 2): P = diag(" + Num(P(0, 0)) + ", " +
                  Num(P(1, 1)) + ") on Delta = [|x - x_bar|, |xi - xi_bar|], " +
                  "lambda_max(A_delta' P A_delta - P + q I) = " + Num(lyapunov_max_eigenvalue) +
                  " (the terminal condition of the paper's stability theorem)";
  w.lyapunov_max_eigenvalue = lyapunov_max_eigenvalue;
  const nlohmann::json figures = {{"terminal_weight_P", {{P(0, 0), P(0, 1)}, {P(1, 0), P(1, 1)}}},
                                  {"terminal_lyapunov_max_eigenvalue", lyapunov_max_eigenvalue}};
  w.figures_json = figures.dump();
  return w;
}

namespace {
/// The LSTM behind the seam; an empty one (n_x = 0) as the unsized plugin model, which the seam's
/// helpers refuse with their own messages.
std::unique_ptr<RecurrentModel> Seam(const LstmModel& model) {
  if (model.nx() >= 1) return MakeLstmRecurrentModel(model);
  std::unique_ptr<PluginObject> empty = LstmPluginFactory()(Options());
  return std::unique_ptr<RecurrentModel>(static_cast<RecurrentModel*>(empty.release()));
}
}  // namespace

std::string CompleteForLstm(MpcSettings& settings, const LstmModel& model) { return settings.Complete(*Seam(model)); }
SteadyStateResult SolveLstmSteadyState(const LstmModel& model, const Eigen::VectorXd& u, int max_iterations) {
  return SolveSteadyState(*Seam(model), u, max_iterations);
}
Eigen::VectorXd LstmSteadyState(const LstmModel& model, const Eigen::VectorXd& u, int max_iterations) {
  return SteadyState(*Seam(model), u, max_iterations);
}
EquilibriumResult FindEquilibrium(const LstmModel& model, const Eigen::VectorXd& y_bar, const Eigen::VectorXd& u_min,
                                  const Eigen::VectorXd& u_max) {
  return FindEquilibrium(*Seam(model), y_bar, u_min, u_max);
}
ModelEquilibrium ComputeEquilibrium(const LstmModel& model, const Eigen::VectorXd& y_bar, const Eigen::VectorXd& u_min,
                                    const Eigen::VectorXd& u_max) {
  return ComputeEquilibrium(*Seam(model), y_bar, u_min, u_max);
}

}  // namespace issmpc
