#pragma once
// The δISS residuals r1, r2 as functions of the eight scalar bounds they are made of (paper, Thm 2,
// Prop. 2, Section "Identification"), written once on a generic scalar type: double for the values,
// BoundsDual for exact partial derivatives with respect to the bounds (the certificate's gradients,
// certificate.cpp; the epigraph form of the δISS penalty of the ceres trainer). Any type with
// +, −, ·, /, construction from double and a tanh found by argument-dependent lookup (e.g.
// ceres::Jet) works too.
#include <Eigen/Core>
#include <cmath>

namespace issmpc {

/// Number and order of the bounds: σ̄_g^f, σ̄_g^i, σ̄_g^o, σ̄_c^c, ‖U_f‖, ‖U_i‖, ‖U_o‖, ‖U_c‖ (the
/// gate order of LstmGate, then the norms in the same order).
constexpr int kNumCertificateBounds = 8;

/// Forward-mode dual number v + Σ_i d_i ε_i over the eight bounds (ε_i ε_j = 0). The arithmetic is
/// in hidden friends, found only for BoundsDual arguments (argument-dependent lookup).
struct BoundsDual {
  using Gradient = Eigen::Matrix<double, kNumCertificateBounds, 1>;
  double v = 0;
  Gradient d = Gradient::Zero();
  BoundsDual() = default;
  BoundsDual(double value) : v(value) {}  // NOLINT: constants convert implicitly
  /// The bound number i (seed of its derivative).
  static BoundsDual Var(double value, int i) {
    BoundsDual x(value);
    x.d[i] = 1.0;
    return x;
  }
  static BoundsDual Of(double v, const Gradient& d) {
    BoundsDual r(v);
    r.d = d;
    return r;
  }
  friend BoundsDual operator+(const BoundsDual& a, const BoundsDual& b) { return Of(a.v + b.v, a.d + b.d); }
  friend BoundsDual operator-(const BoundsDual& a, const BoundsDual& b) { return Of(a.v - b.v, a.d - b.d); }
  friend BoundsDual operator*(const BoundsDual& a, const BoundsDual& b) { return Of(a.v * b.v, a.d * b.v + b.d * a.v); }
  friend BoundsDual operator/(const BoundsDual& a, const BoundsDual& b) {
    return Of(a.v / b.v, (a.d * b.v - b.d * a.v) / (b.v * b.v));
  }
  friend BoundsDual tanh(const BoundsDual& a) {
    const double t = std::tanh(a.v);
    return Of(t, a.d * (1 - t * t));
  }
};

/// What Thm 2 and Prop. 2 derive from the bounds.
template <typename T>
struct DeltaIssTerms {
  T x_bound;    ///< q = σ̄_g^i σ̄_c^c / (1 − σ̄_g^f), eq. (model:bound_x)
  T sigma_c_x;  ///< σ̄_c^x = tanh(q), eq. (model:bound:sigma_c_x)
  T alpha;      ///< α of Thm 2
  T r1, r2;     ///< residuals of eq. (deltaiss:condition), as in Section "Identification"
};

/// Thm 2 and Prop. 2 from the bounds. 1 − σ̄_g^f is an argument of its own so that a caller can pass
/// it without cancellation (σ(−s_f), see LstmBounds::one_minus_sigma_g_f).
template <typename T>
DeltaIssTerms<T> DeltaIssFromBounds(const T& sf, const T& one_minus_sf, const T& si, const T& so, const T& scc,
                                    const T& nUf, const T& nUi, const T& nUo, const T& nUc) {
  using std::tanh;
  DeltaIssTerms<T> out;
  out.x_bound = si * scc / one_minus_sf;
  out.sigma_c_x = tanh(out.x_bound);
  out.alpha = T(0.25) * nUf * out.x_bound + si * nUc + T(0.25) * nUi * scc;
  out.r1 = T(-1.0) + sf + out.alpha * so + T(0.25) * out.sigma_c_x * nUo - T(0.25) * sf * out.sigma_c_x * nUo;
  out.r2 = T(0.25) * sf * out.sigma_c_x * nUo - T(1.0);
  return out;
}

/// r1, r2 of the bounds (order above; 1 − σ̄_g^f taken as 1 − bounds[0]) and, if given,
/// ∂(r1, r2)/∂(bounds) (row 0: r1, row 1: r2). Both are nondecreasing in every bound wherever
/// ¼·σ̄_c^x·‖U_o‖ ≤ 1.
inline void DeltaIssResidualsFromBounds(const double bounds[kNumCertificateBounds], double* r1, double* r2,
                                        Eigen::Matrix<double, 2, kNumCertificateBounds>* partials) {
  BoundsDual b[kNumCertificateBounds];
  for (int i = 0; i < kNumCertificateBounds; ++i) b[i] = BoundsDual::Var(bounds[i], i);
  const DeltaIssTerms<BoundsDual> t =
      DeltaIssFromBounds(b[0], BoundsDual(1.0) - b[0], b[1], b[2], b[3], b[4], b[5], b[6], b[7]);
  *r1 = t.r1.v;
  *r2 = t.r2.v;
  if (partials) {
    partials->row(0) = t.r1.d.transpose();
    partials->row(1) = t.r2.d.transpose();
  }
}

}  // namespace issmpc
