// MPC design quantities (mpc.h): the settings' defaults and checks, the model's equilibria (paper,
// Section "Model Predictive Control design", text before Fig. 4; docs/paper-notes.md#mpc-paper-test) and the terminal
// for any class through the model seam; the default terminal ingredient is in mpc_terminal.cpp (the
// LSTM's own, the paper's P of eq. mpc:P_matrix, is in its class library). MpcProblem is in mpc_problem.cpp, the
// controller in mpc_controller.cpp, the solver seam in mpc_solver.cpp.
#include "issmpc/mpc.h"

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <Eigen/LU>
#include <stdexcept>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <string>
#include <vector>

#include "issmpc/error.h"
#include "issmpc/text.h"

namespace issmpc {
namespace {

std::string VecStr(const Eigen::VectorXd& v) {
  std::string s = "[";
  for (Eigen::Index i = 0; i < v.size(); ++i) s += (i ? ", " : "") + Num(v[i]);
  return s + "]";
}

std::string Dims(Eigen::Index r, Eigen::Index c) { return std::to_string(r) + " × " + std::to_string(c); }

/// Any class through the model seam. The output map y = C_χ χ + b_y is used on the columns of C_χ
/// that are not zero (the LSTM's: the ξ block, so its ȳ = C ξ̄ + b_y has the bits of the LSTM's own
/// output map).
struct SeamOps {
  explicit SeamOps(const RecurrentModel& model) : m(model) {
    Eigen::MatrixXd c;
    Eigen::VectorXd b;
    m.OutputMap(&c, &b);
    Eigen::Index first = c.cols(), last = -1;
    for (Eigen::Index j = 0; j < c.cols(); ++j) {
      if ((c.col(j).array() != 0.0).any()) {
        first = std::min(first, j);
        last = j;
      }
    }
    if (last < 0) first = last = 0;  // y does not depend on χ
    c_first = first;
    c_block = c.middleCols(first, last - first + 1);
  }
  const RecurrentModel& m;
  Eigen::Index c_first = 0;
  Eigen::MatrixXd c_block;  // the columns [c_first, c_first + cols) of C_χ
  int state_dim() const { return m.state_dim(); }
  int nu() const { return m.nu(); }
  int ny() const { return m.ny(); }
  bool empty() const { return m.state_dim() < 1; }
  void Step(const Eigen::VectorXd& chi, const Eigen::VectorXd& u, Eigen::VectorXd& next) const { m.Step(chi, u, next); }
  void Jacobians(const Eigen::VectorXd& chi, const Eigen::VectorXd& u, Eigen::VectorXd& next, Eigen::MatrixXd& A,
                 Eigen::MatrixXd& B) const {
    m.StepJacobians(chi, u, next, A, B);
  }
  void Output(const Eigen::VectorXd& chi, Eigen::VectorXd& y) const { m.Output(chi, y); }
  Eigen::MatrixXd OutputSensitivity(const Eigen::MatrixXd& dchi_du) const {
    return c_block * dchi_du.middleRows(c_first, c_block.cols());
  }
};

/// "" when `m` is a finite, symmetric, positive definite n × n matrix; else what is wrong.
std::string CheckSpd(const char* name, const Eigen::MatrixXd& m, int n, const std::string& size_meaning) {
  const std::string want = std::string("mpc.") + name + " must be a symmetric positive definite " + Dims(n, n) +
                           " matrix (" + size_meaning + ")";
  if (m.rows() != n || m.cols() != n) return want + "; got " + Dims(m.rows(), m.cols());
  if (!m.allFinite()) return want + "; it has non-finite entries";
  const double scale = std::max(1.0, m.cwiseAbs().maxCoeff());
  const double asym = (m - m.transpose()).cwiseAbs().maxCoeff();
  if (asym > 1e-12 * scale) return want + "; it is not symmetric (max |m_ij − m_ji| = " + Num(asym) + ")";
  const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(m, Eigen::EigenvaluesOnly);
  const double lmin = eig.eigenvalues().minCoeff();
  if (!(lmin > 0)) return want + "; its smallest eigenvalue is " + Num(lmin);
  return "";
}

// ---- steady states -----------------------------------------------------------------------------

constexpr double kSteadyTolerance = 1e-12;  // ‖f(χ, u) − χ‖∞ of an accepted steady state

/// Fixed point χ = f(χ, u) from the warm start `chi` (in/out). For a δISS model the iteration
/// contracts (Thm 2: ‖Δ‖ of two trajectories under the same input decays like ρ(A_δ)^k), so it
/// converges from anywhere; once close, Newton steps with (I − ∂f/∂χ) polish the last digits
/// (the contraction alone needs ~ln(1e-12)/ln ρ(A_δ) ≈ 540 steps at ρ = 0.95). Returns ‖f(χ) − χ‖∞.
template <class M>
double SteadyStateFrom(const M& m, const Eigen::VectorXd& u, int max_iterations, Eigen::VectorXd* chi) {
  const int d = m.state_dim();
  Eigen::VectorXd next(d);
  double step = std::numeric_limits<double>::infinity();
  int k = 0;
  for (; k < max_iterations; ++k) {
    m.Step(*chi, u, next);
    step = (next - *chi).lpNorm<Eigen::Infinity>();
    chi->swap(next);
    if (!(step > 1e-9)) break;  // also leaves on NaN, refused below
  }
  if (!std::isfinite(step)) return step;
  Eigen::MatrixXd A(d, d), B(d, m.nu());
  for (int newton = 0; newton < 4 && step > kSteadyTolerance; ++newton) {
    m.Jacobians(*chi, u, next, A, B);
    const Eigen::VectorXd r = next - *chi;  // f(χ) − χ
    const Eigen::VectorXd delta = (Eigen::MatrixXd::Identity(d, d) - A).partialPivLu().solve(r);
    Eigen::VectorXd trial = *chi + delta;
    m.Step(trial, u, next);
    const double trial_step = (next - trial).lpNorm<Eigen::Infinity>();
    if (!(trial_step < step)) break;
    *chi = trial;
    step = trial_step;
  }
  // Fall back on the contraction when Newton did not reach the tolerance.
  for (; k < max_iterations && step > kSteadyTolerance; ++k) {
    m.Step(*chi, u, next);
    step = (next - *chi).lpNorm<Eigen::Infinity>();
    chi->swap(next);
  }
  return step;
}

template <class M>
void CheckInputVector(const M& m, const Eigen::VectorXd& u, const char* what) {
  if (u.size() != m.nu()) {
    throw std::invalid_argument(std::string(what) + " has " + std::to_string(u.size()) +
                                " entries; the model has n_u = " + std::to_string(m.nu()) + " inputs");
  }
  if (!u.allFinite()) throw std::invalid_argument(std::string(what) + " is not finite: " + VecStr(u));
}

/// A steady state that was not found (a numerical outcome: FindEquilibrium turns it into a status).
class NoSteadyState : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// A set-point outside the reachable range (FindEquilibrium turns it into a status).
class Unreachable : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

std::string NoSteadyStateText(const Eigen::VectorXd& u, int max_iterations, double step) {
  return "the model has no steady state for the constant input u = " + VecStr(u) + " (normalised): after " +
         std::to_string(max_iterations) + " iterations ‖f(χ, u) − χ‖∞ = " + Num(step) +
         " > 1e-12; a δISS model (its certificate's delta_iss) always has one";
}

template <class M>
Eigen::VectorXd SteadyStateChecked(const M& m, const Eigen::VectorXd& u, int max_iterations, Eigen::VectorXd* warm) {
  const double step = SteadyStateFrom(m, u, max_iterations, warm);
  if (!(step <= kSteadyTolerance)) throw NoSteadyState(NoSteadyStateText(u, max_iterations, step));
  return *warm;
}

/// Steady state at u with its output and the exact sensitivity dȳ/dū = C_ξ (I − ∂f/∂χ)⁻¹ ∂f/∂u
/// (implicit function theorem on χ̄ = f(χ̄, ū); C_ξ = [0, C]).
struct SteadyPoint {
  Eigen::VectorXd chi, y;
  Eigen::MatrixXd dy_du;
};

template <class M>
SteadyPoint Steady(const M& m, const Eigen::VectorXd& u, Eigen::VectorXd* warm, bool with_sensitivity) {
  SteadyPoint p;
  p.chi = SteadyStateChecked(m, u, 100000, warm);
  p.y.resize(m.ny());
  m.Output(p.chi, p.y);
  if (with_sensitivity) {
    const int d = m.state_dim();
    Eigen::MatrixXd A(d, d), B(d, m.nu());
    Eigen::VectorXd next(d);
    m.Jacobians(p.chi, u, next, A, B);
    const Eigen::MatrixXd dchi_du = (Eigen::MatrixXd::Identity(d, d) - A).partialPivLu().solve(B);
    p.dy_du = m.OutputSensitivity(dchi_du);
  }
  return p;
}

ModelEquilibrium MakeEquilibrium(const Eigen::VectorXd& u, const SteadyPoint& p) { return {u, p.chi, p.y}; }

/// n_u = n_y = 1: bracket the set-point on a grid of ū, then safeguarded Newton (exact dȳ/dū) on
/// the bracket. Between grid points the steady-state output is continuous, so its range over the
/// grid is the reachable range up to the grid spacing.
template <class M>
ModelEquilibrium ScalarEquilibrium(const M& m, double y_bar, double lo, double hi) {
  constexpr int kGrid = 41;
  Eigen::VectorXd u(1), warm = Eigen::VectorXd::Zero(m.state_dim());
  std::vector<double> us(kGrid), hs(kGrid);
  double y_lo = std::numeric_limits<double>::infinity(), y_hi = -y_lo;
  for (int k = 0; k < kGrid; ++k) {
    us[k] = k + 1 == kGrid ? hi : lo + (hi - lo) * k / (kGrid - 1);
    u[0] = us[k];
    const SteadyPoint p = Steady(m, u, &warm, false);
    hs[k] = p.y[0] - y_bar;
    y_lo = std::min(y_lo, p.y[0]);
    y_hi = std::max(y_hi, p.y[0]);
    if (hs[k] == 0) return MakeEquilibrium(u, p);
  }
  // Of the brackets, the one nearest the middle of the input range (a non-monotone model may reach
  // ȳ at several ū; the paper does not choose, the middle keeps the most room for control:
  // docs/paper-notes.md#equilibrium).
  int best = -1;
  const double mid = 0.5 * (lo + hi);
  for (int k = 0; k + 1 < kGrid; ++k) {
    if ((hs[k] < 0) != (hs[k + 1] < 0)) {
      if (best < 0 || std::abs(0.5 * (us[k] + us[k + 1]) - mid) < std::abs(0.5 * (us[best] + us[best + 1]) - mid)) {
        best = k;
      }
    }
  }
  if (best < 0) {
    throw Unreachable("the set-point ȳ = " + Num(y_bar) + " (normalised) cannot be reached: with ū in [" + Num(lo) +
                      ", " + Num(hi) + "] the model's steady-state output spans [" + Num(y_lo) + ", " + Num(y_hi) +
                      "] (normalised); choose ȳ in that range");
  }
  double a = us[best], b = us[best + 1];
  const bool rising = hs[best] < 0;  // h(a) < 0 < h(b) when rising
  double x = 0.5 * (a + b);
  SteadyPoint p;
  for (int it = 0; it < 200; ++it) {
    u[0] = x;
    p = Steady(m, u, &warm, true);
    const double h = p.y[0] - y_bar;
    if (std::abs(h) <= 1e-13 || b - a <= 1e-15 * (1 + std::abs(x))) break;
    if ((h < 0) == rising) {
      a = x;
    } else {
      b = x;
    }
    const double slope = p.dy_du(0, 0);
    double next = slope != 0 && std::isfinite(slope) ? x - h / slope : 0.5 * (a + b);
    if (!(next > a && next < b)) next = 0.5 * (a + b);  // Newton left the bracket: bisect
    x = next;
  }
  return MakeEquilibrium(u, p);
}

/// Square n_u = n_y > 1: damped Newton on ȳ(ū) − ȳ = 0 from the centre of the box with the exact
/// Jacobian, steps projected onto the box.
template <class M>
ModelEquilibrium VectorEquilibrium(const M& m, const Eigen::VectorXd& y_bar, const Eigen::VectorXd& lo,
                                   const Eigen::VectorXd& hi) {
  Eigen::VectorXd warm = Eigen::VectorXd::Zero(m.state_dim());
  Eigen::VectorXd u = 0.5 * (lo + hi);
  SteadyPoint p = Steady(m, u, &warm, true);
  double res = (p.y - y_bar).norm();
  for (int it = 0; it < 100 && res > 1e-12; ++it) {
    const Eigen::VectorXd step = p.dy_du.fullPivLu().solve(y_bar - p.y);
    bool improved = false;
    for (double t = 1.0; t > 1e-6; t *= 0.5) {
      Eigen::VectorXd trial = (u + t * step).cwiseMax(lo).cwiseMin(hi);
      Eigen::VectorXd w = warm;
      SteadyPoint q = Steady(m, trial, &w, true);
      const double r = (q.y - y_bar).norm();
      if (std::isfinite(r) && r < res) {
        u = trial;
        p = q;
        warm = w;
        res = r;
        improved = true;
        break;
      }
    }
    if (!improved) break;
  }
  if (!(res <= 1e-10)) {
    // The outputs at the corners of the box indicate what is reachable.
    const int n = static_cast<int>(lo.size());
    Eigen::VectorXd y_min = Eigen::VectorXd::Constant(m.ny(), std::numeric_limits<double>::infinity());
    Eigen::VectorXd y_max = -y_min;
    for (int corner = 0; corner < (1 << std::min(n, 10)); ++corner) {
      Eigen::VectorXd uc = lo;
      for (int j = 0; j < std::min(n, 10); ++j) {
        if (corner & (1 << j)) uc[j] = hi[j];
      }
      Eigen::VectorXd w = warm;
      const SteadyPoint q = Steady(m, uc, &w, false);
      y_min = y_min.cwiseMin(q.y);
      y_max = y_max.cwiseMax(q.y);
    }
    throw Unreachable("the set-point ȳ = " + VecStr(y_bar) + " (normalised) cannot be reached with ū in the box [" +
                      VecStr(lo) + ", " + VecStr(hi) + "]: Newton stopped at ū = " + VecStr(u) +
                      " with ‖ȳ(ū) − ȳ‖ = " + Num(res) + "; at the corners of the box the steady-state outputs span " +
                      VecStr(y_min) + " to " + VecStr(y_max) + " (normalised)");
  }
  return MakeEquilibrium(u, p);
}

}  // namespace

namespace {

/// MpcSettings::Complete for a model of state_dim states (`state_meaning` says what they are).
std::string CompleteSettings(MpcSettings& s, bool empty, bool finite, int state_dim, int nu,
                             const std::string& state_meaning) {
  if (empty) return "the MPC needs a model: this one has n_x = 0 (load or train one first)";
  if (!finite) return "the MPC's model has non-finite weights";
  if (s.horizon_steps < 1) {
    return "mpc.horizon_steps must be an integer >= 1 (the paper uses N = 10), got " + std::to_string(s.horizon_steps);
  }
  if (s.Q.size() == 0)
    s.Q = MpcSettings::kDefaultStateWeight * Eigen::MatrixXd::Identity(state_dim, state_dim);       // paper: Q = I
  if (s.R.size() == 0) s.R = MpcSettings::kDefaultInputWeight * Eigen::MatrixXd::Identity(nu, nu);  // paper: R = 5
  if (s.u_min.size() == 0) s.u_min = -Eigen::VectorXd::Ones(nu);  // eq. (model:bound_u)
  if (s.u_max.size() == 0) s.u_max = Eigen::VectorXd::Ones(nu);
  std::string e = CheckSpd("Q", s.Q, state_dim, state_meaning);
  if (!e.empty()) return e;
  e = CheckSpd("R", s.R, nu, "weight of u, n_u = " + std::to_string(nu));
  if (!e.empty()) return e;
  if (s.u_min.size() != nu || s.u_max.size() != nu) {
    return "mpc.u_min and mpc.u_max must have n_u = " + std::to_string(nu) + " entries each; got " +
           std::to_string(s.u_min.size()) + " and " + std::to_string(s.u_max.size());
  }
  // The certificate (Thms 1–2; docs/models.md for other classes) and so the terminal weight hold
  // for normalised inputs |u| ≤ 1, eq. (model:bound_u): tighter bounds are fine, wider ones leave
  // the certified region.
  constexpr double kSlack = 1e-12;
  for (int j = 0; j < nu; ++j) {
    const std::string which = nu == 1 ? "" : " (input " + std::to_string(j) + ")";
    const double lo = s.u_min[j], hi = s.u_max[j];
    if (!std::isfinite(lo) || !std::isfinite(hi)) {
      return "mpc.u_min and mpc.u_max must be finite" + which + "; got [" + Num(lo) + ", " + Num(hi) + "]";
    }
    if (!(lo < hi)) return "mpc.u_min must be < mpc.u_max" + which + "; got [" + Num(lo) + ", " + Num(hi) + "]";
    if (lo < -1 - kSlack || hi > 1 + kSlack) {
      return "mpc.u_min and mpc.u_max are normalised input bounds and must lie within [−1, 1] (the range the "
             "certificate holds for, eq. (model:bound_u))" +
             which + "; got [" + Num(lo) + ", " + Num(hi) + "]";
    }
  }
  return "";
}

template <class M>
SteadyStateResult SolveSteadyStateOf(const M& model, const Eigen::VectorXd& u, int max_iterations) {
  if (model.empty()) throw std::invalid_argument("SteadyState: the model is empty (n_x = 0)");
  CheckInputVector(model, u, "the steady-state input u");
  if (max_iterations < 1) {
    throw std::invalid_argument("SteadyState: max_iterations must be >= 1, got " + std::to_string(max_iterations));
  }
  SteadyStateResult r;
  r.chi = Eigen::VectorXd::Zero(model.state_dim());
  const double step = SteadyStateFrom(model, u, max_iterations, &r.chi);
  if (step <= kSteadyTolerance) {
    r.status = SteadyStateResult::Status::kConverged;
  } else {
    r.message = NoSteadyStateText(u, max_iterations, step);
  }
  return r;
}

template <class M>
EquilibriumResult FindEquilibriumOf(const M& model, const Eigen::VectorXd& y_bar, const Eigen::VectorXd& u_min,
                                    const Eigen::VectorXd& u_max) {
  if (model.empty()) throw std::invalid_argument("ComputeEquilibrium: the model is empty (n_x = 0)");
  if (model.nu() != model.ny()) {
    throw std::invalid_argument(
        "the equilibrium for a set-point needs as many inputs as outputs (n_u = n_y); the model has n_u = " +
        std::to_string(model.nu()) + ", n_y = " + std::to_string(model.ny()));
  }
  if (y_bar.size() != model.ny()) {
    throw std::invalid_argument("the set-point ȳ has " + std::to_string(y_bar.size()) +
                                " entries; the model has n_y = " + std::to_string(model.ny()) + " outputs");
  }
  if (!y_bar.allFinite()) throw std::invalid_argument("the set-point ȳ is not finite: " + VecStr(y_bar));
  CheckInputVector(model, u_min, "u_min");
  CheckInputVector(model, u_max, "u_max");
  if (!(u_min.array() < u_max.array()).all()) {
    throw std::invalid_argument("the input bounds must satisfy u_min < u_max; got u_min = " + VecStr(u_min) +
                                ", u_max = " + VecStr(u_max));
  }
  EquilibriumResult r;
  try {
    r.equilibrium = model.nu() == 1 ? ScalarEquilibrium(model, y_bar[0], u_min[0], u_max[0])
                                    : VectorEquilibrium(model, y_bar, u_min, u_max);
    r.status = EquilibriumResult::Status::kFound;
  } catch (const Unreachable& e) {
    r.status = EquilibriumResult::Status::kUnreachable;
    r.message = e.what();
  } catch (const NoSteadyState& e) {
    r.status = EquilibriumResult::Status::kNoSteadyState;
    r.message = e.what();
  }
  return r;
}

template <class R>
R OrThrow(R r) {
  if (!r.ok()) throw std::runtime_error(r.message);
  return r;
}

}  // namespace

/// "" when the output bounds are empty or n_y entries each, not NaN, with y_min < y_max; else what is wrong.
static std::string CheckOutputBounds(const MpcSettings& s, int ny) {
  for (const auto* v : {&s.y_min, &s.y_max}) {
    if (v->size() != 0 && v->size() != ny) {
      return "mpc.output_min and mpc.output_max must be empty or have n_y = " + std::to_string(ny) +
             " entries each; got " + std::to_string(s.y_min.size()) + " and " + std::to_string(s.y_max.size());
    }
    if (v->hasNaN()) return "mpc.output_min and mpc.output_max must not be NaN (use ±inf for no bound)";
  }
  for (int j = 0; j < s.y_min.size() && j < s.y_max.size(); ++j) {
    if (!(s.y_min[j] < s.y_max[j])) {
      return "mpc.output_min must be < mpc.output_max (output " + std::to_string(j) + "); got [" + Num(s.y_min[j]) +
             ", " + Num(s.y_max[j]) + "] (normalised)";
    }
  }
  return "";
}

std::string MpcSettings::Complete(const RecurrentModel& model) {
  const int d = model.state_dim();
  const std::string e = CompleteSettings(*this, d < 1, d >= 1 && model.AllFinite(), d, model.nu(),
                                         "weight of " + model.Description().state);
  return e.empty() ? CheckOutputBounds(*this, model.ny()) : e;
}

SteadyStateResult SolveSteadyState(const RecurrentModel& model, const Eigen::VectorXd& u, int max_iterations) {
  return SolveSteadyStateOf(SeamOps(model), u, max_iterations);
}
Eigen::VectorXd SteadyState(const RecurrentModel& model, const Eigen::VectorXd& u, int max_iterations) {
  return OrThrow(SolveSteadyState(model, u, max_iterations)).chi;
}

EquilibriumResult FindEquilibrium(const RecurrentModel& model, const Eigen::VectorXd& y_bar,
                                  const Eigen::VectorXd& u_min, const Eigen::VectorXd& u_max) {
  if (model.state_dim() < 1) throw std::invalid_argument("ComputeEquilibrium: the model is empty (n_x = 0)");
  return FindEquilibriumOf(SeamOps(model), y_bar, u_min, u_max);
}
ModelEquilibrium ComputeEquilibrium(const RecurrentModel& model, const Eigen::VectorXd& y_bar,
                                    const Eigen::VectorXd& u_min, const Eigen::VectorXd& u_max) {
  return OrThrow(FindEquilibrium(model, y_bar, u_min, u_max)).equilibrium;
}

}  // namespace issmpc
