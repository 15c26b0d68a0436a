#pragma once
// A linear model behind the model seam, random stable linear systems and the textbook Kalman filter: the
// known answers of the observers (tests/ukf_test.cpp, tests/mhe_test.cpp) are checked against these.
#include <Eigen/Core>
#include <Eigen/LU>
#include <Eigen/SVD>
#include <algorithm>
#include <cstdio>
#include <memory>
#include <string>
#include <utility>

#include "issmpc/error.h"
#include "issmpc/model.h"
#include "issmpc/rng.h"

namespace issmpc::test {

/// χ⁺ = A χ + B u, y = C χ + b_y behind the model seam (the core only); θ = [vec A; vec B; vec C; b_y].
class LinearModel final : public RecurrentModel {
 public:
  LinearModel(Eigen::MatrixXd A, Eigen::MatrixXd B, Eigen::MatrixXd C, Eigen::VectorXd b_y)
      : A_(std::move(A)), B_(std::move(B)), C_(std::move(C)), b_y_(std::move(b_y)) {
    const int n = static_cast<int>(A_.rows());
    SetSizes(ModelShape{static_cast<int>(B_.cols()), static_cast<int>(C_.rows()), {n}}, n,
             static_cast<int>(A_.size() + B_.size() + C_.size() + b_y_.size()));
  }

 private:
  void DoInitialize(const ModelShape& /*shape*/, std::uint64_t /*seed*/) override {
    throw InputError("linear test model: built from its matrices only");
  }
  void DoLoadWeights(const ModelShape& /*shape*/, const std::string& /*weights_json*/,
                     const std::string& source) override {
    throw InputError(source + ": the linear test model has no file");
  }
  std::string DoWeightsJson() const override { return "{}"; }
  void DoGetParams(double* theta) const override {
    for (const Eigen::MatrixXd* m : {&A_, &B_, &C_}) theta = std::copy(m->data(), m->data() + m->size(), theta);
    std::copy(b_y_.data(), b_y_.data() + b_y_.size(), theta);
  }
  void DoSetParams(const double* theta) override {
    for (Eigen::MatrixXd* m : {&A_, &B_, &C_}) {
      std::copy(theta, theta + m->size(), m->data());
      theta += m->size();
    }
    std::copy(theta, theta + b_y_.size(), b_y_.data());
  }
  std::unique_ptr<RecurrentModel> DoClone() const override { return std::make_unique<LinearModel>(*this); }
  void DoStep(const Eigen::Ref<const Eigen::VectorXd>& chi, const Eigen::Ref<const Eigen::VectorXd>& u,
              Eigen::Ref<Eigen::VectorXd> chi_next) const override {
    chi_next = A_ * chi + B_ * u;  // evaluated into a temporary first: aliasing is safe
  }
  void DoStepJacobians(const Eigen::Ref<const Eigen::VectorXd>& chi, const Eigen::Ref<const Eigen::VectorXd>& u,
                       Eigen::Ref<Eigen::VectorXd> chi_next, Eigen::Ref<Eigen::MatrixXd> d_chi,
                       Eigen::Ref<Eigen::MatrixXd> d_u) const override {
    DoStep(chi, u, chi_next);
    d_chi = A_;
    d_u = B_;
  }
  void DoOutput(const Eigen::Ref<const Eigen::VectorXd>& chi, Eigen::Ref<Eigen::VectorXd> y) const override {
    y = C_ * chi + b_y_;
  }
  void DoOutputMap(Eigen::MatrixXd* c_chi, Eigen::VectorXd* b_y) const override {
    *c_chi = C_;
    *b_y = b_y_;
  }
  std::string DoClassName() const override { return "linear_test"; }
  ModelCapabilities DoCapabilities() const override { return {}; }

  Eigen::MatrixXd A_, B_, C_;
  Eigen::VectorXd b_y_;
};

/// A random stable linear system: n states, n_u inputs, n_y outputs, ‖A‖₂ = 0.95 (seeded).
struct LinearSystem {
  Eigen::MatrixXd A, B, C;
  Eigen::VectorXd b_y;
};

inline LinearSystem RandomSystem(int n, int nu, int ny, std::uint64_t seed) {
  Rng rng(seed, 5);
  auto draw = [&](int r, int c) {
    Eigen::MatrixXd m(r, c);
    for (Eigen::Index k = 0; k < m.size(); ++k) m.data()[k] = rng.Uniform(-1.0, 1.0);
    return m;
  };
  LinearSystem s{draw(n, n), draw(n, nu), draw(ny, n), draw(ny, 1).col(0)};
  s.A *= 0.95 / Eigen::JacobiSVD<Eigen::MatrixXd>(s.A).singularValues()[0];
  return s;
}

/// A vector as a YAML list with every digit ("[a, b]"), for plugin options.
inline std::string List(const Eigen::VectorXd& v) {
  std::string s = "[";
  char buf[32];
  for (Eigen::Index i = 0; i < v.size(); ++i) {
    std::snprintf(buf, sizeof buf, "%.17g", v[i]);
    s += (i ? ", " : "") + std::string(buf);
  }
  return s + "]";
}

/// The Kalman filter in predictor form (the order of observer.h: update with y(k), then predict with
/// u(k)), from the textbook: K = P Hᵀ (H P Hᵀ + R)⁻¹, x ← x + K (y − H x − b), P ← (I − K H) P;
/// x ← F x + G u, P ← F P Fᵀ + Q.
struct KalmanFilter {
  Eigen::MatrixXd F, G, H, Q, R, P;
  Eigen::VectorXd b, x;
  void Step(const Eigen::VectorXd& u, const Eigen::VectorXd& y) {
    const Eigen::MatrixXd S = H * P * H.transpose() + R;
    const Eigen::MatrixXd K = P * H.transpose() * S.inverse();
    x += K * (y - H * x - b);
    P = (Eigen::MatrixXd::Identity(P.rows(), P.cols()) - K * H) * P;
    x = F * x + G * u;
    P = F * P * F.transpose() + Q;
  }
};

/// The textbook filter for `sys` with the diagonal covariances q, r, p0 of χ (and qd, pd0 of d offset-free,
/// on [χ; d]: F = diag(A, I), H = [C  I], y = C χ + b_y + d), started at x = 0.
inline KalmanFilter MakeKalmanFilter(const LinearSystem& sys, const Eigen::VectorXd& q, const Eigen::VectorXd& r,
                                     const Eigen::VectorXd& p0, double qd, double pd0, bool offset_free) {
  const int n = static_cast<int>(sys.A.rows()), ny = static_cast<int>(sys.C.rows());
  const int na = offset_free ? n + ny : n;
  KalmanFilter kf;
  kf.F = Eigen::MatrixXd::Identity(na, na);
  kf.F.topLeftCorner(n, n) = sys.A;
  kf.G = Eigen::MatrixXd::Zero(na, sys.B.cols());
  kf.G.topRows(n) = sys.B;
  kf.H = Eigen::MatrixXd::Zero(ny, na);
  kf.H.leftCols(n) = sys.C;
  if (offset_free) kf.H.rightCols(ny).setIdentity();
  kf.b = sys.b_y;
  Eigen::VectorXd qa = Eigen::VectorXd::Constant(na, qd), pa = Eigen::VectorXd::Constant(na, pd0);
  qa.head(n) = q;
  pa.head(n) = p0;
  kf.Q = qa.asDiagonal();
  kf.R = r.asDiagonal();
  kf.P = pa.asDiagonal();
  kf.x = Eigen::VectorXd::Zero(na);
  return kf;
}

}  // namespace issmpc::test
