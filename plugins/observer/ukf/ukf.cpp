// observer/ukf: an unscented Kalman filter (Julier & Uhlmann 1997) with the scaled sigma points of Wan &
// van der Merwe ("The unscented Kalman filter for nonlinear estimation", 2000, eq. (15)) on the state χ of a
// model of any class (the LSTM: [x; ξ], 2n_x), in the predictor form of observer/ekf and observer.h's timing:
// the estimate held at sample k is χ̂(k|k−1) with covariance P(k|k−1); Update(u(k), y_m(k)) does
//   measurement update at χ̂(k|k−1):  the output map of every model class is affine, y = C_χ χ + b_y
//                                     (RecurrentModel::OutputMap), and the unscented transform of an affine map
//                                     is exact, so this is the Kalman filter's update: H = C_χ, S = H P Hᵀ + R,
//                                     K = P Hᵀ S⁻¹, χ̂(k|k) = χ̂(k|k−1) + K (y_m(k) − ŷ(k)),
//                                     P(k|k) = (I − K H) P (I − K H)ᵀ + K R Kᵀ   (Joseph form)
//                                     (the numbers sigma points through g would give, without their rounding)
//   time update with u(k):            P(k|k) = L Lᵀ (Cholesky), c = n + λ = α²(n + κ), the 2n + 1 points
//                                     X₀ = χ̂(k|k), X_±j = χ̂(k|k) ± √c L_j, Y_i = f(X_i, u(k)),
//                                     χ̂(k+1|k) = Σ W_iᵐ Y_i,  P(k+1|k) = Σ W_iᶜ (Y_i − χ̂⁺)(Y_i − χ̂⁺)ᵀ + Q
//                                     with W₀ᵐ = 1 − n/c, W₀ᶜ = W₀ᵐ + 1 − α² + β, W_±jᵐ = W_±jᶜ = 1/(2c)
// with f the model's step (the LSTM: eq. model:lstm), n the filter's state size. The sums are formed in deviations
// from Y₀ (χ̂⁺ = Y₀ + Σ W_±j (Y_±j − Y₀)), so the large weights of a small α (|W₀| ≈ 1/α²) multiply differences of
// nearby points, not the points: the rounding stays near ε/α² (2.8e-10 at α = 1e-3 in tests/ukf_test.cpp's known
// answer). Defaults α = 1e-3, β = 2, κ = 0:
// docs/paper-notes.md#ukf-sigma-points, measured in docs/design-notes/ukf.md.
// Offset-free (Observer::EnableOutputDisturbance, docs/paper-notes.md#offset-free) the filter runs on the
// augmented state [χ; d] of y = g(χ) + d, d⁺ = d, as the EKF: H = [C_χ  I], Q = diag(Q_χ, q_d I), the innovation
// y_m − ŷ − d̂. The sigma points span [χ; d]; their d part passes unchanged, and since L is lower triangular the
// points of the d columns (j ≥ state_dim) have the χ part χ̂, whose step is Y₀'s: 2 state_dim + 1 model steps
// either way. Not part of the paper (its observer is lstm_observer); no stability certificate is needed.
// Everything is in the model's normalised units.
#include <Eigen/Cholesky>
#include <cmath>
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

/// The options and their defaults; the schema takes its defaults from here. The noise options mean what
/// observer/ekf's of the same names mean, with the same defaults.
struct UkfOptions {
  /// Diagonal of Q of χ (normalised units²): 1 or state_dim values, each ≥ 0.
  std::vector<double> process_noise_variance{1e-6};
  /// Diagonal of R (normalised output units²): 1 or n_y values, each > 0 (docs/paper-notes.md#ekf-measurement-noise).
  std::vector<double> measurement_noise_variance{1.6e-4};
  /// Diagonal of P(0|−1) (normalised units²), also Reset()'s: 1 or state_dim values, each > 0.
  std::vector<double> initial_covariance{0.1};
  /// Offset-free: variance q_d of d's random walk per sample (normalised units²), > 0.
  double output_disturbance_variance = 1e-5;
  /// Offset-free: initial variance of d (normalised units²), also Reset()'s, > 0.
  double output_disturbance_initial_variance = 1e-2;
  /// α: the points' spread √(α²(n + κ)) in units of P's Cholesky columns (dimensionless), in [1e-4, 1].
  double sigma_point_alpha = 1e-3;
  /// β: prior knowledge of the distribution in W₀ᶜ (dimensionless, ≥ 0); 2 is optimal for a Gaussian.
  double sigma_point_beta = 2.0;
  /// κ: secondary scaling (dimensionless); n + κ > 0 is checked at Initialize.
  double sigma_point_kappa = 0.0;
};

std::vector<OptionSpec> Schema() {
  const UkfOptions d;
  return {
      OptionSpec::DoubleList("process_noise_variance", d.process_noise_variance,
                             "Diagonal of the process noise covariance Q of the model state chi (the LSTM: [x; xi]; "
                             "normalised units squared): one value for every state, or state_dim values (the LSTM: "
                             "x1..x_nx, xi1..xi_nx). >= 0. As observer ekf's.",
                             0.0, 1e6, 1),
      OptionSpec::DoubleList(
          "measurement_noise_variance", d.measurement_noise_variance,
          "Diagonal of the measurement noise covariance R (normalised output units squared): one value for every "
          "output or n_y values. > 0. Default as observer ekf's: docs/paper-notes.md#ekf-measurement-noise, std "
          "0.02 pH over the normalised pH range of about 3.1 pH (std 0.0128 normalised).",
          1e-300, 1e6, 1),
      OptionSpec::DoubleList("initial_covariance", d.initial_covariance,
                             "Diagonal of the initial covariance P(0|-1) (normalised units squared), also used by "
                             "Reset(): one value for every state, or state_dim values. > 0. As observer ekf's.",
                             1e-300, 1e6, 1),
      OptionSpec::Double("output_disturbance_variance", d.output_disturbance_variance,
                         "Offset-free MPC only: variance q_d of the output disturbance's random walk d+ = d + w per "
                         "sample (normalised units squared). As observer ekf's.",
                         0.0, 1e6, true),
      OptionSpec::Double("output_disturbance_initial_variance", d.output_disturbance_initial_variance,
                         "Offset-free MPC only: initial variance of d (normalised units squared), also used by "
                         "Reset().",
                         0.0, 1e6, true),
      OptionSpec::Double("sigma_point_alpha", d.sigma_point_alpha,
                         "Spread alpha of the scaled sigma points (dimensionless): they lie at the estimate plus and "
                         "minus sqrt(alpha^2 (n + kappa)) times the columns of the Cholesky factor of P, n the "
                         "filter's state size (state_dim, + n_y offset-free). Small alpha keeps them near the "
                         "estimate, where the model's saturating gates are sampled locally; 1e-3 is Wan and van der "
                         "Merwe's usual value (docs/paper-notes.md#ukf-sigma-points). In [1e-4, 1].",
                         1e-4, 1.0),
      OptionSpec::Double("sigma_point_beta", d.sigma_point_beta,
                         "beta of the scaled sigma points (dimensionless): adds 1 - alpha^2 + beta to the centre "
                         "point's covariance weight (prior knowledge of the distribution); 2 is optimal for a "
                         "Gaussian. In [0, 1000].",
                         0.0, 1e3),
      OptionSpec::Double("sigma_point_kappa", d.sigma_point_kappa,
                         "kappa of the scaled sigma points (dimensionless secondary scaling): 0 is the usual value, "
                         "3 - n Julier's for a Gaussian. n + kappa must be > 0 for the filter's state size n, "
                         "checked when the observer is designed. In [-1000, 1000].",
                         -1e3, 1e3),
  };
}

/// The weights of the scaled unscented transform for n entries (Wan & van der Merwe 2000, eq. (15)).
struct SigmaWeights {
  double spread = 0;  ///< √c, c = n + λ = α²(n + κ) (formed directly: n + λ by subtraction loses digits)
  double mean0 = 0;   ///< W₀ᵐ = λ/c = 1 − n/c
  double cov0 = 0;    ///< W₀ᶜ = W₀ᵐ + 1 − α² + β
  double each = 0;    ///< W_±jᵐ = W_±jᶜ = 1/(2c), j = 1..n
};

SigmaWeights MakeWeights(int n, double alpha, double beta, double kappa) {
  const double c = alpha * alpha * (n + kappa);
  SigmaWeights w;
  w.spread = std::sqrt(c);
  w.mean0 = 1.0 - n / c;
  w.cov0 = w.mean0 + 1.0 - alpha * alpha + beta;
  w.each = 0.5 / c;
  return w;
}

class Ukf final : public issmpc::Observer {
 public:
  explicit Ukf(const issmpc::Options& o) {
    opt_.process_noise_variance = o.GetDoubleList("process_noise_variance");
    opt_.measurement_noise_variance = o.GetDoubleList("measurement_noise_variance");
    opt_.initial_covariance = o.GetDoubleList("initial_covariance");
    opt_.output_disturbance_variance = o.GetDouble("output_disturbance_variance");
    opt_.output_disturbance_initial_variance = o.GetDouble("output_disturbance_initial_variance");
    opt_.sigma_point_alpha = o.GetDouble("sigma_point_alpha");
    opt_.sigma_point_beta = o.GetDouble("sigma_point_beta");
    opt_.sigma_point_kappa = o.GetDouble("sigma_point_kappa");
  }

 private:
  static ObserverResult Invalid(std::string message) {
    ObserverResult res;
    res.status = ObserverStatus::kInvalidInput;
    res.message = std::move(message);
    return res;
  }

  ObserverResult DoInitialize(const issmpc::RecurrentModel& model, issmpc::ObserverDesign* design) override {
    const int ns = model.state_dim(), ny = model.ny();
    Eigen::VectorXd q, r, p0;
    for (const std::string& bad :
         {issmpc::ExpandDiagonalOption("ukf", "process_noise_variance", opt_.process_noise_variance, ns,
                                       "state (state_dim)", &q),
          issmpc::ExpandDiagonalOption("ukf", "measurement_noise_variance", opt_.measurement_noise_variance, ny,
                                       "output (n_y)", &r),
          issmpc::ExpandDiagonalOption("ukf", "initial_covariance", opt_.initial_covariance, ns, "state (state_dim)",
                                       &p0)}) {
      if (!bad.empty()) return Invalid(bad);
    }
    // The augmented filter (n = ns + ny) has a larger n + κ, so the model's state size is the one to check.
    if (!(ns + opt_.sigma_point_kappa > 0)) {
      return Invalid("ukf: option sigma_point_kappa = " + Num(opt_.sigma_point_kappa) + " gives n + kappa = " +
                     Num(ns + opt_.sigma_point_kappa) + " for the model's n = " + std::to_string(ns) +
                     " states; n + kappa must be > 0 (kappa = 0 is the usual choice, 3 - n Julier's)");
    }
    Q_ = q.asDiagonal();
    R_ = r.asDiagonal();
    P0_ = p0.asDiagonal();
    Eigen::VectorXd b_y;
    model.OutputMap(&H_, &b_y);  // y = C_χ χ + b_y (the LSTM: C_χ = [0, C])
    augmented_ = false;
    ns_ = ns;
    SizeWork(ns, ny);
    P_ = P0_;
    design->description = "unscented Kalman filter on chi (predictor form, " + std::to_string(2 * ns + 1) +
                          " scaled sigma points: alpha = " + Num(opt_.sigma_point_alpha) +
                          ", beta = " + Num(opt_.sigma_point_beta) + ", kappa = " + Num(opt_.sigma_point_kappa) +
                          "; exact linear measurement update, Joseph form): Q = " + Num(q.maxCoeff()) +
                          (q.minCoeff() == q.maxCoeff() ? "" : " (max)") + ", R = " + Num(r.maxCoeff()) +
                          (r.minCoeff() == r.maxCoeff() ? "" : " (max)") + ", P0 = " + Num(p0.maxCoeff()) +
                          (p0.minCoeff() == p0.maxCoeff() ? "" : " (max)");
    design->values = {{"process_noise_variance_max", q.maxCoeff()}, {"measurement_noise_variance_max", r.maxCoeff()},
                      {"initial_covariance_max", p0.maxCoeff()},    {"sigma_points", 2.0 * ns + 1.0},
                      {"sigma_point_weight_mean0", weights_.mean0}, {"sigma_point_weight_cov0", weights_.cov0}};
    return {};
  }

  /// The weights and work arrays for a filter state of n entries (no allocation in DoUpdate afterwards).
  void SizeWork(int n, int ny) {
    weights_ = MakeWeights(n, opt_.sigma_point_alpha, opt_.sigma_point_beta, opt_.sigma_point_kappa);
    Pw_.resize(n, n);
    T_.resize(n, n);
    IKH_.resize(n, n);
    L_.resize(n, n);
    D_.resize(n, 2 * n);
    HP_.resize(ny, n);
    KT_.resize(ny, n);
    RKT_.resize(ny, n);
    S_.resize(ny, ny);
    // Size the factors by factoring identities: a moved-in LLT(n) carries an unset status (UBSan:
    // invalid ComputationInfo load).
    llt_s_.compute(Eigen::MatrixXd::Identity(ny, ny));
    llt_p_.compute(Eigen::MatrixXd::Identity(n, n));
    nu_.resize(ny);
    chi_post_.resize(n);
    y0_.resize(ns_);
    x_.resize(ns_);
    delta_.resize(n);
  }

  /// [χ; d]: H = [C_χ  I], Q = diag(Q_χ, q_d I), P0 = diag(P0_χ, p_d0 I); d̂ = 0 and its variance p_d0.
  ObserverResult DoEnableOutputDisturbance() override {
    if (augmented_) return {};
    const int ny = static_cast<int>(H_.rows()), n = ns_ + ny;
    auto augment = [&](const Eigen::MatrixXd& m, double d_value) {
      Eigen::MatrixXd a = Eigen::MatrixXd::Zero(n, n);
      a.topLeftCorner(ns_, ns_) = m;
      a.bottomRightCorner(ny, ny).diagonal().setConstant(d_value);
      return a;
    };
    Q_ = augment(Q_, opt_.output_disturbance_variance);
    P_ = augment(P_, opt_.output_disturbance_initial_variance);
    P0_ = augment(P0_, opt_.output_disturbance_initial_variance);
    Eigen::MatrixXd h(ny, n);
    h << H_, Eigen::MatrixXd::Identity(ny, ny);
    H_ = h;
    d_hat_ = Eigen::VectorXd::Zero(ny);
    augmented_ = true;
    SizeWork(n, ny);
    return {};
  }
  const Eigen::VectorXd* DoOutputDisturbance() const override { return augmented_ ? &d_hat_ : nullptr; }

  void DoReset(const Eigen::VectorXd& /*chi0*/) override { P_ = P0_; }

  ObserverResult DoUpdate(const Eigen::VectorXd& u, const Eigen::VectorXd& y_measured, const Eigen::VectorXd& y_hat,
                          Eigen::VectorXd* chi) override {
    ObserverResult r = MeasurementUpdate(y_measured, y_hat, *chi);
    if (!r.ok()) return r;
    r = TimeUpdate(u);
    if (!r.ok()) return r;
    const int n = static_cast<int>(P_.rows());
    if (!Pw_.allFinite() || !chi_post_.allFinite()) {
      return Failure("the covariance or the estimate became non-finite");
    }
    P_.swap(Pw_);  // commit only a good step (the seam keeps the estimate otherwise)
    *chi = chi_post_.head(ns_);
    if (augmented_) d_hat_ = chi_post_.tail(n - ns_);
    return {};
  }

  /// χ̂(k|k−1), P_ → χ̂(k|k) in chi_post_, P(k|k) in Pw_: the Kalman update of the affine output map (exact UT).
  ObserverResult MeasurementUpdate(const Eigen::VectorXd& y_measured, const Eigen::VectorXd& y_hat,
                                   const Eigen::VectorXd& chi) {
    const int n = static_cast<int>(P_.rows());
    HP_.noalias() = H_ * P_;
    S_.noalias() = HP_ * H_.transpose();
    S_ += R_;
    llt_s_.compute(S_);
    if (llt_s_.info() != Eigen::Success) {
      return Failure("the innovation covariance S = H P H' + R is not positive definite");
    }
    KT_ = HP_;
    llt_s_.solveInPlace(KT_);  // Kᵀ = S⁻¹ H P (P symmetric)
    nu_ = y_measured - y_hat;
    chi_post_.head(ns_) = chi;
    if (augmented_) {
      nu_ -= d_hat_;
      chi_post_.tail(n - ns_) = d_hat_;
    }
    chi_post_.noalias() += KT_.transpose() * nu_;
    IKH_.setIdentity();
    IKH_.noalias() -= KT_.transpose() * H_;
    T_.noalias() = IKH_ * P_;
    Pw_.noalias() = T_ * IKH_.transpose();
    RKT_.noalias() = R_ * KT_;
    Pw_.noalias() += KT_.transpose() * RKT_;  // + K R Kᵀ
    return {};
  }

  /// χ̂(k|k) in chi_post_, P(k|k) in Pw_ → χ̂(k+1|k) in chi_post_, P(k+1|k) in Pw_ (the unscented transform
  /// of f(·, u(k)), in deviations D_i = Y_i − Y₀ from the centre point; d⁺ = d).
  ObserverResult TimeUpdate(const Eigen::VectorXd& u) {
    const int ns = ns_, n = static_cast<int>(P_.rows()), nd = n - ns;
    llt_p_.compute(Pw_);
    if (llt_p_.info() != Eigen::Success) {
      return Failure("the covariance P(k|k) is not positive definite (its Cholesky factorisation failed)");
    }
    L_ = llt_p_.matrixL();  // the strictly upper part is set to 0
    L_ *= weights_.spread;  // √c L: column j is X_+j − X₀
    model().Step(chi_post_.head(ns), u, y0_);
    for (int j = 0; j < n; ++j) {
      for (int side = 0; side < 2; ++side) {
        const double sign = side == 0 ? 1.0 : -1.0;
        auto dev = D_.col(2 * j + side);
        if (j < ns) {
          x_ = chi_post_.head(ns) + sign * L_.col(j).head(ns);
          model().Step(x_, u, dev.head(ns));
          dev.head(ns) -= y0_;
        } else {
          dev.head(ns).setZero();  // L_'s column j ≥ ns is 0 in χ: the point's step is Y₀'s
        }
        dev.tail(nd) = sign * L_.col(j).tail(nd);  // d⁺ = d: the deviation of d is the point's own
      }
    }
    // χ̂⁺ = Y₀ + δ, δ = Σ W_j D_j; P⁺ = Σ W_j (D_j − δ)(D_j − δ)ᵀ + W₀ᶜ δ δᵀ + Q (Y₀ − χ̂⁺ = −δ).
    delta_.noalias() = weights_.each * D_.rowwise().sum();
    chi_post_.head(ns) = y0_;
    chi_post_ += delta_;
    D_.colwise() -= delta_;
    Pw_.noalias() = weights_.each * D_ * D_.transpose();
    Pw_.noalias() += weights_.cov0 * delta_ * delta_.transpose();
    Pw_ += Q_;
    for (int c = 0; c < n; ++c) {
      for (int r = c + 1; r < n; ++r) Pw_(r, c) = Pw_(c, r) = 0.5 * (Pw_(r, c) + Pw_(c, r));
    }
    return {};
  }

  static ObserverResult Failure(const char* what) {
    ObserverResult r;
    r.status = ObserverStatus::kNumericalFailure;
    r.message = std::string("ukf: ") + what + "; the previous estimate and covariance are kept";
    return r;
  }

  UkfOptions opt_;
  SigmaWeights weights_;    // for the filter's current state size
  bool augmented_ = false;  // the filter runs on [χ; d] (EnableOutputDisturbance)
  int ns_ = 0;              // state_dim of the model
  Eigen::MatrixXd Q_, R_, P0_, H_, P_, Pw_, T_, IKH_, L_, D_, HP_, KT_, RKT_, S_;
  Eigen::LLT<Eigen::MatrixXd> llt_s_, llt_p_;
  Eigen::VectorXd nu_, chi_post_, y0_, x_, delta_, d_hat_;
};

}  // namespace

ISSMPC_PLUGIN_ENTRY(registrar) {
  issmpc::PluginDescriptor descriptor;
  descriptor.name = "ukf";
  descriptor.description =
      "Unscented Kalman filter on the model state chi, any class (the LSTM's [x; xi]; predictor form, scaled sigma "
      "points through the model's step, exact linear measurement update)";
  descriptor.options = Schema();
  registrar.Add<issmpc::Observer, Ukf>(std::move(descriptor));
}
