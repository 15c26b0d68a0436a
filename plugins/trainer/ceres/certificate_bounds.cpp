#include "certificate_bounds.h"

#include <cmath>

namespace issmpc_ceres {
namespace {

// Forward-mode dual number over the 8 bounds, so r1 and r2 are written once, as in the paper.
struct Dual {
  double v = 0;
  Eigen::Matrix<double, kNumBounds, 1> d = Eigen::Matrix<double, kNumBounds, 1>::Zero();
  Dual() = default;
  Dual(double value) : v(value) {}  // NOLINT: constants convert implicitly
  static Dual Var(double value, int i) {
    Dual x(value);
    x.d[i] = 1.0;
    return x;
  }
};
Dual operator+(const Dual& a, const Dual& b) {
  Dual r;
  r.v = a.v + b.v;
  r.d = a.d + b.d;
  return r;
}
Dual operator-(const Dual& a, const Dual& b) {
  Dual r;
  r.v = a.v - b.v;
  r.d = a.d - b.d;
  return r;
}
Dual operator*(const Dual& a, const Dual& b) {
  Dual r;
  r.v = a.v * b.v;
  r.d = a.d * b.v + b.d * a.v;
  return r;
}
Dual operator/(const Dual& a, const Dual& b) {
  Dual r;
  r.v = a.v / b.v;
  r.d = (a.d * b.v - b.d * a.v) / (b.v * b.v);
  return r;
}
Dual Tanh(const Dual& a) {
  Dual r;
  r.v = std::tanh(a.v);
  r.d = a.d * (1 - r.v * r.v);
  return r;
}

}  // namespace

void ResidualsFromBounds(const double b[kNumBounds], double* r1, double* r2,
                         Eigen::Matrix<double, 2, kNumBounds>* partials) {
  const Dual sf = Dual::Var(b[0], 0), si = Dual::Var(b[1], 1), so = Dual::Var(b[2], 2), scc = Dual::Var(b[3], 3);
  const Dual nf = Dual::Var(b[4], 4), ni = Dual::Var(b[5], 5), no = Dual::Var(b[6], 6), nc = Dual::Var(b[7], 7);
  const Dual q = si * scc / (Dual(1.0) - sf);                                // eq. (model:bound_x)
  const Dual scx = Tanh(q);                                                  // σ̄_c^x, eq. (model:bound:sigma_c_x)
  const Dual alpha = Dual(0.25) * nf * q + si * nc + Dual(0.25) * ni * scc;  // Thm 2
  // r1, r2 as defined in Section "Identification" (the two sides of eq. (deltaiss:condition)).
  const Dual d1 = Dual(-1.0) + sf + alpha * so + Dual(0.25) * scx * no - Dual(0.25) * sf * scx * no;
  const Dual d2 = Dual(0.25) * sf * scx * no - Dual(1.0);
  *r1 = d1.v;
  *r2 = d2.v;
  if (partials) {
    partials->row(0) = d1.d.transpose();
    partials->row(1) = d2.d.transpose();
  }
}

}  // namespace issmpc_ceres
