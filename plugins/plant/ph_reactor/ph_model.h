#pragma once
// Pure physics of the Hall–Seborg pH neutralisation reactor (Hall & Seborg 1989), as used in the
// paper's Section "Illustrative example", eq. (processEq1), with the corrections of
// docs/paper-notes.md#ph-wa3-sign, docs/paper-notes.md#ph-charge-balance, docs/paper-notes.md#ph-odes. Header-only and
// free of CVODE and of the framework, so the tests can check it directly; the plugin (ph_reactor.cpp) wraps it in an
// issmpc::Plant.
//
// State x = (W_a4 [M], W_b4 [M], h [cm]): the reaction invariants of the effluent and the level of
// tank 1. Input u = q3 [mL/s] (alkaline stream); disturbance d = q2 [mL/s] (buffer stream), held
// constant. Output y = pH, the root of the charge balance c(x, y) = 0.
//
// Units: flows in mL/s = cm³/s, areas in cm², levels in cm, so dh/dt is in cm/s and
// q·W/(A1·h) is in M/s.
#include <cmath>
#include <limits>

namespace issmpc::ph {

/// Parameters of the reactor; defaults are the paper's table "Nominal operating conditions" with
/// W_a3 = −3.05·10⁻³ M (docs/paper-notes.md#ph-wa3-sign).
struct PhParameters {
  double z_cm = 11.5;       ///< z: distance from the tank bottom down to the effluent outlet q4, cm
  double cv4 = 4.59;        ///< C_v4: outlet valve coefficient, q4 = C_v4·(h + z)^n, mL/s per cm^n
  double n = 0.607;         ///< n: outlet exponent, dimensionless
  double pk1 = 6.35;        ///< pK1 of H2CO3
  double pk2 = 10.25;       ///< pK2 of H2CO3 (HCO3⁻)
  double wa1_M = 3.0e-3;    ///< W_a1: acid stream q1 (HNO3)
  double wb1_M = 0.0;       ///< W_b1
  double wa2_M = -0.03;     ///< W_a2: buffer stream q2 (NaHCO3)
  double wb2_M = 0.03;      ///< W_b2
  double wa3_M = -3.05e-3;  ///< W_a3: alkaline stream q3 (NaOH + NaHCO3), negative (docs/paper-notes.md#ph-wa3-sign)
  double wb3_M = 5.0e-5;    ///< W_b3
  double q1_mL_s = 16.6;    ///< q1: acid flow (disturbance, constant)
  double q2_mL_s = 0.55;    ///< q2: buffer flow d (disturbance, constant)
  double a1_cm2 = 207.0;    ///< A1: cross-section of tank 1
};

inline constexpr double kLn10 = 2.302585092994045684;
/// The pH bracket of docs/paper-notes.md#ph-charge-balance: every physical state has its root inside.
inline constexpr double kPhLow = -1.0;
inline constexpr double kPhHigh = 15.0;
/// Convergence tolerance of SolvePh on the pH (about 1e-12 pH units).
inline constexpr double kPhTolerance = 1e-12;

inline double Pow10(double e) { return std::exp(kLn10 * e); }

/// Charge balance c(x, y) of docs/paper-notes.md#ph-charge-balance (the hydroxide term is −10^(−y)), in M:
///   c = W_a + 10^(y−14) − 10^(−y) + W_b·(1 + 2·10^(y−pK2)) / (1 + 10^(pK1−y) + 10^(y−pK2)).
/// Strictly increasing in y for W_b >= 0.
inline double ChargeBalance(double wa_M, double wb_M, double ph, double pk1, double pk2) {
  const double a = Pow10(pk1 - ph);
  const double b = Pow10(ph - pk2);
  return wa_M + Pow10(ph - 14.0) - Pow10(-ph) + wb_M * (1.0 + 2.0 * b) / (1.0 + a + b);
}

/// dc/dy, in M per pH unit: ln10·(10^(y−14) + 10^(−y)) + W_b·ln10·(a + b + 4ab)/(1 + a + b)²,
/// with a = 10^(pK1−y), b = 10^(y−pK2). Positive for W_b >= 0.
inline double ChargeBalanceSlope(double wb_M, double ph, double pk1, double pk2) {
  const double a = Pow10(pk1 - ph);
  const double b = Pow10(ph - pk2);
  const double d = 1.0 + a + b;
  return kLn10 * (Pow10(ph - 14.0) + Pow10(-ph) + wb_M * (a + b + 4.0 * a * b) / (d * d));
}

/// Outcome of SolvePh.
struct PhRoot {
  double ph = std::numeric_limits<double>::quiet_NaN();
  int iterations = 0;
  /// False when c(x, y) has no sign change on [kPhLow, kPhHigh] (|W_a| of order 10 M, far outside
  /// anything the plant reaches) or an argument is not finite; `ph` is then the bracket end that is
  /// closest to the root (or NaN for non-finite arguments).
  bool bracketed = false;
};

/// The pH: the unique root of ChargeBalance in [kPhLow, kPhHigh], by Newton's method safeguarded by
/// bisection (every iterate stays inside a shrinking sign-change bracket), to kPhTolerance.
/// No allocation; typically 5–10 iterations from `guess`.
inline PhRoot SolvePh(double wa_M, double wb_M, double pk1, double pk2, double guess = 7.0) {
  PhRoot r;
  if (!std::isfinite(wa_M) || !std::isfinite(wb_M) || !std::isfinite(pk1) || !std::isfinite(pk2)) return r;
  double lo = kPhLow, hi = kPhHigh;
  const double f_lo = ChargeBalance(wa_M, wb_M, lo, pk1, pk2);
  const double f_hi = ChargeBalance(wa_M, wb_M, hi, pk1, pk2);
  if (f_lo >= 0.0) {
    r.ph = lo;
    r.bracketed = (f_lo == 0.0);
    return r;
  }
  if (f_hi <= 0.0) {
    r.ph = hi;
    r.bracketed = (f_hi == 0.0);
    return r;
  }
  r.bracketed = true;
  double y = (std::isfinite(guess) && guess > lo && guess < hi) ? guess : 0.5 * (lo + hi);
  for (int it = 1; it <= 200; ++it) {
    r.iterations = it;
    const double f = ChargeBalance(wa_M, wb_M, y, pk1, pk2);
    if (f == 0.0) break;
    if (f < 0.0)
      lo = y;
    else
      hi = y;
    const double slope = ChargeBalanceSlope(wb_M, y, pk1, pk2);
    double y_next = y - f / slope;
    // Newton outside the bracket (or a useless slope): bisect instead.
    if (!(y_next > lo && y_next < hi)) y_next = 0.5 * (lo + hi);
    const double step = std::fabs(y_next - y);
    y = y_next;
    if (step <= kPhTolerance || hi - lo <= kPhTolerance) break;
  }
  r.ph = y;
  return r;
}

/// C_v4·z^n, mL/s: the outflow of a just-empty tank. A constant total inflow must exceed it for a
/// steady state with h > 0 to exist.
inline double EmptyTankOutflow(const PhParameters& p) { return p.cv4 * std::pow(p.z_cm, p.n); }

/// Right-hand side of docs/paper-notes.md#ph-odes at x = (W_a4, W_b4, h) with input q3 (mL/s):
///   dW_a4/dt = [q1(W_a1 − W_a4) + q2(W_a2 − W_a4) + q3(W_a3 − W_a4)] / (A1·h)
///   dW_b4/dt = the same with W_b
///   dh/dt    = [q1 + q2 + q3 − C_v4·(h + z)^n] / A1
/// Precondition: h + z > 0 (h > 0 in the physical domain).
inline void Derivatives(const PhParameters& p, double q3, const double* x, double* dx) {
  const double q = p.q1_mL_s + p.q2_mL_s + q3;
  const double inv_volume = 1.0 / (p.a1_cm2 * x[2]);
  dx[0] = (p.q1_mL_s * p.wa1_M + p.q2_mL_s * p.wa2_M + q3 * p.wa3_M - q * x[0]) * inv_volume;
  dx[1] = (p.q1_mL_s * p.wb1_M + p.q2_mL_s * p.wb2_M + q3 * p.wb3_M - q * x[1]) * inv_volume;
  dx[2] = (q - p.cv4 * std::pow(x[2] + p.z_cm, p.n)) / p.a1_cm2;
}

/// Analytic Jacobian ∂f/∂x of Derivatives, row-major jac[3*i + j] = ∂f_i/∂x_j.
inline void Jacobian(const PhParameters& p, double q3, const double* x, double* jac) {
  const double q = p.q1_mL_s + p.q2_mL_s + q3;
  const double h = x[2];
  const double inv_volume = 1.0 / (p.a1_cm2 * h);
  const double na = p.q1_mL_s * p.wa1_M + p.q2_mL_s * p.wa2_M + q3 * p.wa3_M - q * x[0];
  const double nb = p.q1_mL_s * p.wb1_M + p.q2_mL_s * p.wb2_M + q3 * p.wb3_M - q * x[1];
  jac[0] = -q * inv_volume;
  jac[1] = 0.0;
  jac[2] = -na * inv_volume / h;
  jac[3] = 0.0;
  jac[4] = -q * inv_volume;
  jac[5] = -nb * inv_volume / h;
  jac[6] = 0.0;
  jac[7] = 0.0;
  jac[8] = -p.cv4 * p.n * std::pow(h + p.z_cm, p.n - 1.0) / p.a1_cm2;
}

/// Steady state under constant q3: W_a4 = (q1 W_a1 + q2 W_a2 + q3 W_a3)/(q1 + q2 + q3), the same for
/// W_b4, and h from C_v4·(h + z)^n = q1 + q2 + q3. Returns false (x untouched) when the total inflow
/// cannot hold h > 0, i.e. q1 + q2 + q3 <= C_v4·z^n. Precondition: q3 finite and >= 0.
inline bool SteadyState(const PhParameters& p, double q3, double* x) {
  const double q = p.q1_mL_s + p.q2_mL_s + q3;
  if (!(q > EmptyTankOutflow(p))) return false;
  x[0] = (p.q1_mL_s * p.wa1_M + p.q2_mL_s * p.wa2_M + q3 * p.wa3_M) / q;
  x[1] = (p.q1_mL_s * p.wb1_M + p.q2_mL_s * p.wb2_M + q3 * p.wb3_M) / q;
  x[2] = std::pow(q / p.cv4, 1.0 / p.n) - p.z_cm;
  return x[2] > 0.0;
}

}  // namespace issmpc::ph
