// observer/ekf: an extended Kalman filter on the state χ of a model of any class (the LSTM: [x; ξ], 2n_x), in predictor
// form to match observer.h's timing: the estimate held at sample k is χ̂(k|k−1) with covariance P(k|k−1); Update(u(k),
// y_m(k)) does
//   measurement update at χ̂(k|k−1):  H = ∂y/∂χ = C_χ (LSTM: [0  C]),  S = H P Hᵀ + R,  K = P Hᵀ S⁻¹,
//                                     χ̂(k|k) = χ̂(k|k−1) + K (y_m(k) − ŷ(k)),
//                                     P(k|k) = (I − K H) P (I − K H)ᵀ + K R Kᵀ   (Joseph form: stays SPD)
//   time update with u(k):            χ̂(k+1|k) = f(χ̂(k|k), u(k)),  F = ∂f/∂χ at (χ̂(k|k), u(k)),
//                                     P(k+1|k) = F P(k|k) Fᵀ + Q                  (then symmetrised)
// with f the model's step (the LSTM: eq. model:lstm) and F its exact Jacobian (RecurrentModel::StepJacobians).
// Offset-free (Observer::EnableOutputDisturbance, docs/paper-notes.md#offset-free) the filter runs on the
// augmented state [χ; d] of y = g(χ) + d, d⁺ = d: H = [C_χ  I], F = diag(∂f/∂χ, I), Q = diag(Q_χ, q_d I),
// the innovation y_m − ŷ − d̂; the gain of d is then the Kalman gain of the random walk, not a fixed L_d.
// Not part of the paper (its observer is lstm_observer); offered as the usual alternative with no
// stability certificate requirement. Everything is in the model's normalised units.
#include <Eigen/Cholesky>
#include <cstdio>
#include <string>
#include <utility>
#include <vector>

#include "issmpc/observer.h"
#include "issmpc/options.h"
#include "issmpc/plugin.h"
#include "issmpc/text.h"

namespace {

using issmpc::Num;
using issmpc::ObserverResult;
using issmpc::ObserverStatus;
using issmpc::OptionSpec;

std::vector<OptionSpec> Schema() {
  return {
      OptionSpec::DoubleList("process_noise_variance", {1e-6},
                             "Diagonal of the process noise covariance Q of the LSTM state chi = [x; xi] "
                             "(normalised units squared): one value for every state, or 2 n_x values in the "
                             "order x1..x_nx, xi1..xi_nx. >= 0.",
                             0.0, 1e6, 1),
      OptionSpec::DoubleList(
          "measurement_noise_variance", {1.6e-4},
          "Diagonal of the measurement noise covariance R (normalised output units squared): "
          "one value for every output or n_y values. > 0. Default: docs/paper-notes.md#ekf-measurement-noise, std "
          "0.02 pH over the normalised pH range of about 3.1 pH (std 0.0128 normalised).",
          1e-300, 1e6, 1),
      OptionSpec::DoubleList("initial_covariance", {0.1},
                             "Diagonal of the initial covariance P(0|-1) (normalised units squared), also used by "
                             "Reset(): one value for every state, or 2 n_x values. > 0 (the LSTM state lies in "
                             "|xi| < 1, |x| <= x_bound of the certificate, so 0.1-1 is uninformative).",
                             1e-300, 1e6, 1),
      OptionSpec::Double("output_disturbance_variance", 1e-5,
                         "Offset-free MPC only: variance q_d of the output disturbance's random walk d+ = d + w per "
                         "sample (normalised units squared). With the default measurement noise its steady Kalman gain "
                         "is about 0.22, like control.disturbance_filter_gain's 0.2.",
                         0.0, 1e6, true),
      OptionSpec::Double(
          "output_disturbance_initial_variance", 1e-2,
          "Offset-free MPC only: initial variance of d (normalised units squared), also used by Reset().", 0.0, 1e6,
          true),
  };
}

class Ekf final : public issmpc::Observer {
 public:
  explicit Ekf(const issmpc::Options& o)
      : q_(o.GetDoubleList("process_noise_variance")),
        r_(o.GetDoubleList("measurement_noise_variance")),
        p0_(o.GetDoubleList("initial_covariance")),
        qd_(o.GetDouble("output_disturbance_variance")),
        pd0_(o.GetDouble("output_disturbance_initial_variance")) {}

 private:
  ObserverResult DoInitialize(const issmpc::RecurrentModel& model, issmpc::ObserverDesign* design) override {
    const int ns = model.state_dim(), ny = model.ny(), nu = model.nu();
    Eigen::VectorXd q, r, p0;
    for (const std::string& bad :
         {issmpc::ExpandDiagonalOption("ekf", "process_noise_variance", q_, ns, "state (2 n_x)", &q),
          issmpc::ExpandDiagonalOption("ekf", "measurement_noise_variance", r_, ny, "output (n_y)", &r),
          issmpc::ExpandDiagonalOption("ekf", "initial_covariance", p0_, ns, "state (2 n_x)", &p0)}) {
      if (!bad.empty()) {
        ObserverResult res;
        res.status = ObserverStatus::kInvalidInput;
        res.message = bad;
        return res;
      }
    }
    Q_ = q.asDiagonal();
    R_ = r.asDiagonal();
    P0_ = p0.asDiagonal();
    Eigen::VectorXd b_y;
    model.OutputMap(&H_, &b_y);  // y = C_χ χ + b_y (the LSTM: C_χ = [0, C])
    augmented_ = false;
    ns_ = ns;
    SizeWork(ns, ny, nu);
    P_ = P0_;
    design->description =
        "extended Kalman filter on chi (predictor form, exact Jacobians, Joseph update): Q = " + Num(q.maxCoeff()) +
        (q.minCoeff() == q.maxCoeff() ? "" : " (max)") + ", R = " + Num(r.maxCoeff()) +
        (r.minCoeff() == r.maxCoeff() ? "" : " (max)") + ", P0 = " + Num(p0.maxCoeff()) +
        (p0.minCoeff() == p0.maxCoeff() ? "" : " (max)");
    design->values = {{"process_noise_variance_max", q.maxCoeff()},
                      {"measurement_noise_variance_max", r.maxCoeff()},
                      {"initial_covariance_max", p0.maxCoeff()}};
    return {};
  }

  /// The work arrays for a filter state of n entries (no allocation in DoUpdate afterwards).
  void SizeWork(int n, int ny, int nu) {
    Pw_.resize(n, n);
    T_.resize(n, n);
    IKH_.resize(n, n);
    F_ = Eigen::MatrixXd::Identity(n, n);  // the d block of the augmented filter stays I
    G_.resize(ns_, nu);
    HP_.resize(ny, n);
    KT_.resize(ny, n);
    RKT_.resize(ny, n);
    S_.resize(ny, ny);
    // Size the factor by factoring an identity: a moved-in LLT(n) carries an unset status (UBSan:
    // invalid ComputationInfo load).
    llt_.compute(Eigen::MatrixXd::Identity(ny, ny));
    nu_.resize(ny);
    chi_post_.resize(n);
    chi_next_.resize(ns_);
  }

  /// [χ; d]: H = [C_χ  I], Q = diag(Q_χ, q_d I), P0 = diag(P0_χ, p_d0 I); d̂ = 0 and its variance p_d0.
  ObserverResult DoEnableOutputDisturbance() override {
    if (augmented_) return {};
    const int ny = static_cast<int>(H_.rows()), n = ns_ + ny, nu = static_cast<int>(G_.cols());
    auto augment = [&](const Eigen::MatrixXd& m, double d_value) {
      Eigen::MatrixXd a = Eigen::MatrixXd::Zero(n, n);
      a.topLeftCorner(ns_, ns_) = m;
      a.bottomRightCorner(ny, ny).diagonal().setConstant(d_value);
      return a;
    };
    Q_ = augment(Q_, qd_);
    P_ = augment(P_, pd0_);
    P0_ = augment(P0_, pd0_);
    Eigen::MatrixXd h(ny, n);
    h << H_, Eigen::MatrixXd::Identity(ny, ny);
    H_ = h;
    d_hat_ = Eigen::VectorXd::Zero(ny);
    augmented_ = true;
    SizeWork(n, ny, nu);
    return {};
  }
  const Eigen::VectorXd* DoOutputDisturbance() const override { return augmented_ ? &d_hat_ : nullptr; }

  void DoReset(const Eigen::VectorXd& /*chi0*/) override { P_ = P0_; }

  ObserverResult DoUpdate(const Eigen::VectorXd& u, const Eigen::VectorXd& y_measured, const Eigen::VectorXd& y_hat,
                          Eigen::VectorXd* chi) override {
    const int ns = ns_, n = static_cast<int>(P_.rows());
    // Measurement update at χ̂(k|k−1) (and d̂(k|k−1) when augmented: ŷ + d̂ is the output estimate).
    HP_.noalias() = H_ * P_;
    S_.noalias() = HP_ * H_.transpose();
    S_ += R_;
    llt_.compute(S_);
    if (llt_.info() != Eigen::Success)
      return Failure("the innovation covariance S = H P H' + R is not positive definite");
    KT_ = HP_;
    llt_.solveInPlace(KT_);  // Kᵀ = S⁻¹ H P (P symmetric)
    nu_ = y_measured - y_hat;
    chi_post_.head(ns) = *chi;
    if (augmented_) {
      nu_ -= d_hat_;
      chi_post_.tail(n - ns) = d_hat_;
    }
    chi_post_.noalias() += KT_.transpose() * nu_;
    IKH_.setIdentity();
    IKH_.noalias() -= KT_.transpose() * H_;
    T_.noalias() = IKH_ * P_;
    Pw_.noalias() = T_ * IKH_.transpose();
    RKT_.noalias() = R_ * KT_;
    Pw_.noalias() += KT_.transpose() * RKT_;  // + K R Kᵀ
    // Time update with u(k), Jacobian at χ̂(k|k) (d⁺ = d: F's d block is I).
    model().StepJacobians(chi_post_.head(ns), u, chi_next_, F_.topLeftCorner(ns, ns), G_);
    T_.noalias() = F_ * Pw_;
    Pw_.noalias() = T_ * F_.transpose();
    Pw_ += Q_;
    for (int c = 0; c < n; ++c) {
      for (int r = c + 1; r < n; ++r) Pw_(r, c) = Pw_(c, r) = 0.5 * (Pw_(r, c) + Pw_(c, r));
    }
    if (!Pw_.allFinite() || !chi_next_.allFinite() || !chi_post_.allFinite()) {
      return Failure("the covariance or the estimate became non-finite");
    }
    P_.swap(Pw_);  // commit only a good step (the seam keeps the estimate otherwise)
    *chi = chi_next_;
    if (augmented_) d_hat_ = chi_post_.tail(n - ns);
    return {};
  }

  static ObserverResult Failure(const char* what) {
    ObserverResult r;
    r.status = ObserverStatus::kNumericalFailure;
    r.message = std::string("ekf: ") + what + "; the previous estimate and covariance are kept";
    return r;
  }

  std::vector<double> q_, r_, p0_;
  double qd_ = 0, pd0_ = 0;
  bool augmented_ = false;  // the filter runs on [χ; d] (EnableOutputDisturbance)
  int ns_ = 0;              // state_dim of the model
  Eigen::MatrixXd Q_, R_, P0_, H_, P_, Pw_, T_, IKH_, F_, G_, HP_, KT_, RKT_, S_;
  Eigen::LLT<Eigen::MatrixXd> llt_;
  Eigen::VectorXd nu_, chi_post_, chi_next_, d_hat_;
};

}  // namespace

ISSMPC_PLUGIN_ENTRY(registrar) {
  issmpc::PluginDescriptor descriptor;
  descriptor.name = "ekf";
  descriptor.description =
      "Extended Kalman filter on the model state chi, any class (the LSTM's [x; xi]; predictor form, exact Jacobians, "
      "Joseph form)";
  descriptor.options = Schema();
  registrar.Add<issmpc::Observer, Ekf>(std::move(descriptor));
}
