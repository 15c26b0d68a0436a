// model/tanh_rnn: a model class written out of tree, the worked example of docs/writing-a-plugin.md.
//
// The Elman network with a tanh state update, in normalised units:
//     x⁺ = tanh(A x + B u + b),      y = C x + b_y,
// state χ = x (n_x), θ = [vec(A); vec(B); b; vec(C); b_y] (column-major vec).
//
// Its certificate is one line of analysis: tanh is 1-Lipschitz entry by entry, so for two runs
//     ‖x₁⁺ − x₂⁺‖∞ ≤ ‖A‖∞ ‖x₁ − x₂‖∞ + ‖B‖∞ ‖u₁ − u₂‖∞,
// a contraction when ‖A‖∞ < 1: then the network is δISS (and ISS), whatever u_max. The residual
// ν = ‖A‖∞ − 1 (largest absolute row sum, minus one) is what the training penalty pushes below −ε.
// The invariant set is the unit box: tanh maps into (−1, 1).
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <memory>
#include <sstream>
#include <string>
#include <utility>

#include <Eigen/Core>

#include "issmpc/error.h"          // InputError
#include "issmpc/model.h"          // the model category's base class
#include "issmpc/model_weights.h"  // the model file's "weights" object, with located errors
#include "issmpc/plugin.h"         // ISSMPC_PLUGIN_ENTRY, PluginDescriptor
#include "issmpc/rng.h"            // seeded initial weights

namespace {

using issmpc::ModelShape;

/// The weights and the step; sizes n (state), m (inputs), p (outputs).
struct TanhRnn {
  Eigen::MatrixXd A, B, C;
  Eigen::VectorXd b, b_y;
  int n() const { return static_cast<int>(A.rows()); }
  int m() const { return static_cast<int>(B.cols()); }
  int p() const { return static_cast<int>(C.rows()); }
  int num_params() const { return n() * n() + n() * m() + n() + p() * n() + p(); }
  // Offsets of the blocks of θ.
  int off_B() const { return n() * n(); }
  int off_b() const { return off_B() + n() * m(); }
  int off_C() const { return off_b() + n(); }
  int off_by() const { return off_C() + p() * n(); }

  void Resize(int nx, int nu, int ny) {
    A.setZero(nx, nx);
    B.setZero(nx, nu);
    b.setZero(nx);
    C.setZero(ny, nx);
    b_y.setZero(ny);
  }
  void GetParams(double* theta) const {
    Eigen::Map<Eigen::MatrixXd>(theta, n(), n()) = A;
    Eigen::Map<Eigen::MatrixXd>(theta + off_B(), n(), m()) = B;
    Eigen::Map<Eigen::VectorXd>(theta + off_b(), n()) = b;
    Eigen::Map<Eigen::MatrixXd>(theta + off_C(), p(), n()) = C;
    Eigen::Map<Eigen::VectorXd>(theta + off_by(), p()) = b_y;
  }
  void SetParams(const double* theta) {
    A = Eigen::Map<const Eigen::MatrixXd>(theta, n(), n());
    B = Eigen::Map<const Eigen::MatrixXd>(theta + off_B(), n(), m());
    b = Eigen::Map<const Eigen::VectorXd>(theta + off_b(), n());
    C = Eigen::Map<const Eigen::MatrixXd>(theta + off_C(), p(), n());
    b_y = Eigen::Map<const Eigen::VectorXd>(theta + off_by(), p());
  }
  /// x⁺ = tanh(A x + B u + b). The pre-activations go to a stack buffer first, so x_next may alias x
  /// and concurrent calls (one evaluator per thread) share nothing; no heap allocation up to n_x = 256.
  template <class X, class U, class XN>
  void Step(const X& x, const U& u, XN&& x_next) const {
    constexpr int kStack = 256;
    double stack[kStack];
    Eigen::VectorXd heap;  // only for larger networks
    double* pre = stack;
    if (n() > kStack) {
      heap.resize(n());
      pre = heap.data();
    }
    for (int i = 0; i < n(); ++i) {
      double s = b[i];
      for (int j = 0; j < n(); ++j) s += A(i, j) * x[j];
      for (int j = 0; j < m(); ++j) s += B(i, j) * u[j];
      pre[i] = s;
    }
    for (int i = 0; i < n(); ++i) x_next[i] = std::tanh(pre[i]);
  }
};

/// Free-run MSE with its gradient by back-propagation through time, and residuals with their
/// Jacobian by forward sensitivities (the two things trainers ask of a model class).
class TanhRnnSequence final : public issmpc::ModelSequenceEvaluator {
 public:
  explicit TanhRnnSequence(const TanhRnn& model) : model_(model) {}

 private:
  /// x(0..T) of the free run into x_ (n × (T + 1)); y(k) = C x(k) + b_y.
  void Forward(const Eigen::MatrixXd& u, const Eigen::VectorXd& chi0) {
    const Eigen::Index T = u.rows();
    x_.resize(model_.n(), T + 1);
    x_.col(0) = chi0;
    for (Eigen::Index k = 0; k < T; ++k) model_.Step(x_.col(k), u.row(k), x_.col(k + 1));
  }

  double DoMse(const Eigen::MatrixXd& u, const Eigen::MatrixXd& y_target, int washout, const Eigen::VectorXd& chi0,
               Eigen::VectorXd* gradient) override {
    Forward(u, chi0);
    const int T = static_cast<int>(u.rows()), n = model_.n(), p = model_.p();
    const double scale = 1.0 / (static_cast<double>(p) * (T - washout));
    e_.setZero(p, T);
    for (int k = washout; k < T; ++k) e_.col(k) = model_.C * x_.col(k) + model_.b_y - y_target.row(k).transpose();
    const double mse = scale * e_.squaredNorm();
    if (gradient == nullptr) return mse;
    // λ(k) = ∂MSE/∂x(k): λ(k) = 2·scale·Cᵀ e(k) + Aᵀ (d(k) ∘ λ(k+1)), d(k) = 1 − x(k+1)².
    Eigen::Map<Eigen::MatrixXd> gA(gradient->data(), n, n), gB(gradient->data() + model_.off_B(), n, model_.m()),
        gC(gradient->data() + model_.off_C(), p, n);
    Eigen::Map<Eigen::VectorXd> gb(gradient->data() + model_.off_b(), n), gby(gradient->data() + model_.off_by(), p);
    lambda_.setZero(n);
    for (int k = T - 1; k >= 0; --k) {
      if (k < T - 1) {
#ifndef WRONG_GRADIENT
        g_ = (1.0 - x_.col(k + 1).array().square()).matrix().cwiseProduct(lambda_);
#else  // the defect the conformance checks must catch: tanh' forgotten in back-propagation
        g_ = lambda_;
#endif
        gA += g_ * x_.col(k).transpose();
        gB += g_ * u.row(k);
        gb += g_;
        lambda_ = model_.A.transpose() * g_;
      } else {
        lambda_.setZero();
      }
      lambda_ += 2.0 * scale * model_.C.transpose() * e_.col(k);
      gC += 2.0 * scale * e_.col(k) * x_.col(k).transpose();
      gby += 2.0 * scale * e_.col(k);
    }
    return mse;
  }

  void DoResiduals(const Eigen::MatrixXd& u, const Eigen::MatrixXd& y_target, int washout, const Eigen::VectorXd& chi0,
                   double* residuals, double* jacobian_row_major) override {
    Forward(u, chi0);
    const int T = static_cast<int>(u.rows()), n = model_.n(), p = model_.p(), P = model_.num_params();
    S_.setZero(n, P);  // S(k) = ∂x(k)/∂θ, S(0) = 0
    S_next_.resize(n, P);
    for (int k = 0; k < T; ++k) {
      if (k >= washout) {
        const int row0 = (k - washout) * p;
        Eigen::Map<Eigen::VectorXd>(residuals + row0, p) =
            model_.C * x_.col(k) + model_.b_y - y_target.row(k).transpose();
        if (jacobian_row_major != nullptr) {
          using RowMajor = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
          Eigen::Map<RowMajor> J(jacobian_row_major + static_cast<std::ptrdiff_t>(row0) * P, p, P);
          J = model_.C * S_;
          for (int i = 0; i < p; ++i) {
            for (int j = 0; j < n; ++j) J(i, model_.off_C() + i + j * p) += x_(j, k);  // ∂(C x)/∂C_ij
            J(i, model_.off_by() + i) += 1.0;
          }
        }
      }
      if (jacobian_row_major == nullptr || k == T - 1) continue;
      // S(k+1) = D(k) (A S(k) + ∂(A x + B u + b)/∂θ at fixed x(k)), D(k) = diag(1 − x(k+1)²).
      S_next_.noalias() = model_.A * S_;
      S_.swap(S_next_);
      for (int i = 0; i < n; ++i) {
        for (int j = 0; j < n; ++j) S_(i, i + j * n) += x_(j, k);
        for (int j = 0; j < model_.m(); ++j) S_(i, model_.off_B() + i + j * n) += u(k, j);
        S_(i, model_.off_b() + i) += 1.0;
      }
      S_ = (1.0 - x_.col(k + 1).array().square()).matrix().asDiagonal() * S_;  // row scaling: in place
    }
  }

  const TanhRnn& model_;
  Eigen::MatrixXd x_, e_, S_, S_next_;  // work arrays, kept between calls
  Eigen::VectorXd lambda_, g_;
};

class TanhRnnModel final : public issmpc::RecurrentModel {
 public:
  explicit TanhRnnModel(const issmpc::Options& /*options*/) {}

 private:
  void Adopt(const ModelShape& shape, TanhRnn model) {
    model_ = std::move(model);
    SetSizes(shape, shape.layers[0], model_.num_params());
  }
  static void CheckShape(const ModelShape& shape, const std::string& source) {
    if (shape.layers.size() != 1) {
      throw issmpc::InputError(source + ": the tanh_rnn model class has one layer, got " +
                               std::to_string(shape.layers.size()));
    }
  }
  void DoInitialize(const ModelShape& shape, std::uint64_t seed) override {
    CheckShape(shape, "model shape");
    TanhRnn m;
    m.Resize(shape.layers[0], shape.nu, shape.ny);
    issmpc::Rng rng(seed, 0x7A11);
    // Uniform weights; A scaled to ‖A‖∞ = 0.5, so a fresh network is certified with clearance.
    auto fill = [&](Eigen::MatrixXd& w) { w = w.unaryExpr([&](double) { return rng.Uniform(-1.0, 1.0); }); };
    fill(m.A);
    fill(m.B);
    fill(m.C);
    m.A *= 0.5 / std::max(1e-12, m.A.cwiseAbs().rowwise().sum().maxCoeff());
    Adopt(shape, std::move(m));
  }
  void DoLoadWeights(const ModelShape& shape, const std::string& weights_json, const std::string& source) override {
    CheckShape(shape, source);
    const issmpc::WeightsReader w(weights_json, source);
    const int n = shape.layers[0];
    TanhRnn m;
    m.A = w.Matrix("A", n, n);
    m.B = w.Matrix("B", n, shape.nu);
    m.b = w.Vector("b", n);
    m.C = w.Matrix("C", shape.ny, n);
    m.b_y = w.Vector("b_y", shape.ny);
    Adopt(shape, std::move(m));
  }
  std::string DoWeightsJson() const override {
    issmpc::WeightsWriter w;
    w.Matrix("A", model_.A);
    w.Matrix("B", model_.B);
    w.Vector("b", model_.b);
    w.Matrix("C", model_.C);
    w.Vector("b_y", model_.b_y);
    return w.Json();
  }
  void DoGetParams(double* theta) const override { model_.GetParams(theta); }
  void DoSetParams(const double* theta) override { model_.SetParams(theta); }
  std::unique_ptr<issmpc::RecurrentModel> DoClone() const override {
    auto copy = std::make_unique<TanhRnnModel>(issmpc::Options());
    copy->Adopt(shape(), model_);
    return copy;
  }

  // ---- Dynamics: χ = x.
  void DoStep(const Eigen::Ref<const Eigen::VectorXd>& chi, const Eigen::Ref<const Eigen::VectorXd>& u,
              Eigen::Ref<Eigen::VectorXd> chi_next) const override {
    model_.Step(chi, u, chi_next);
  }
  void DoStepJacobians(const Eigen::Ref<const Eigen::VectorXd>& chi, const Eigen::Ref<const Eigen::VectorXd>& u,
                       Eigen::Ref<Eigen::VectorXd> chi_next, Eigen::Ref<Eigen::MatrixXd> d_chi,
                       Eigen::Ref<Eigen::MatrixXd> d_u) const override {
    model_.Step(chi, u, chi_next);  // χ is read before χ⁺ is written
    for (int i = 0; i < model_.n(); ++i) {
      const double d = 1.0 - chi_next[i] * chi_next[i];  // tanh' = 1 − tanh²
      d_chi.row(i) = d * model_.A.row(i);
      d_u.row(i) = d * model_.B.row(i);
    }
  }
  void DoOutput(const Eigen::Ref<const Eigen::VectorXd>& chi, Eigen::Ref<Eigen::VectorXd> y) const override {
    y.noalias() = model_.C * chi;
    y += model_.b_y;
  }
  void DoOutputMap(Eigen::MatrixXd* c_chi, Eigen::VectorXd* b_y) const override {
    *c_chi = model_.C;
    *b_y = model_.b_y;
  }
  // What it offers beyond the core: a certificate, its penalty, a sequence evaluator, the box ‖x‖∞ ≤ 1.
  issmpc::ModelCapabilities DoCapabilities() const override {
    using C = issmpc::ModelCapability;
    return {C::kCertificate, C::kTrainingPenalty, C::kSequenceEvaluator, C::kInvariantBox};
  }
  std::unique_ptr<issmpc::ModelSequenceEvaluator> DoMakeSequenceEvaluator() const override {
    return std::make_unique<TanhRnnSequence>(model_);
  }

  // ---- Stability: ν = ‖A‖∞ − 1 < 0.
  issmpc::ModelCertificate DoCertify(double u_max) const override {
    const double norm_a = model_.A.cwiseAbs().rowwise().sum().maxCoeff();
    issmpc::ModelCertificate c;
    c.u_max = u_max;
    c.delta_iss = c.iss = norm_a < 1.0;
    c.residual_names = {"norm_A_inf_minus_1"};
    c.residuals = Eigen::VectorXd::Constant(1, norm_a - 1.0);
    std::ostringstream json;
    json.precision(17);
    json << R"({"u_max": )" << u_max << R"(, "norm_A_inf": )" << norm_a << R"(, "delta_iss": )"
         << (c.delta_iss ? "true" : "false") << "}";
    c.json = json.str();
    return c;
  }
  /// smoothing δ = 0: ν with the subgradient sign(A_i*j) on the largest row i*. δ > 0: the smooth
  /// upper bound ν̃ = δ log Σ_i exp(s_i / δ) − 1, s_i = Σ_j √(A_ij² + δ²) ≥ Σ_j |A_ij|.
  void DoStabilityResiduals(double /*u_max*/, double smoothing, Eigen::VectorXd* residuals,
                            Eigen::MatrixXd* gradients) const override {
    const int n = model_.n();
    const double d = smoothing;
    const Eigen::MatrixXd abs_a =
        d == 0 ? model_.A.cwiseAbs().eval() : (model_.A.array().square() + d * d).sqrt().matrix().eval();
    const Eigen::VectorXd s = abs_a.rowwise().sum();
    Eigen::Index top = 0;
    const double s_max = s.maxCoeff(&top);
    Eigen::VectorXd weight = Eigen::VectorXd::Zero(n);  // ∂ν/∂s_i
    double value = s_max;
    if (d == 0) {
      weight[top] = 1.0;
    } else {
      weight = ((s.array() - s_max) / d).exp().matrix();
      const double sum = weight.sum();
      value = s_max + d * std::log(sum);
      weight /= sum;
    }
    *residuals = Eigen::VectorXd::Constant(1, value - 1.0);
    if (gradients == nullptr) return;
    gradients->setZero(num_params(), 1);
    for (int j = 0; j < n; ++j)
      for (int i = 0; i < n; ++i) {
        const double a = model_.A(i, j);
        const double ds = d == 0 ? (a > 0 ? 1.0 : (a < 0 ? -1.0 : 0.0)) : a / abs_a(i, j);
        (*gradients)(i + j * n, 0) = weight[i] * ds;
      }
  }
  Eigen::VectorXd DoStateBound(double /*u_max*/) const override { return Eigen::VectorXd::Ones(model_.n()); }

  TanhRnn model_;
};

}  // namespace

ISSMPC_PLUGIN_ENTRY(registrar) {
  issmpc::PluginDescriptor descriptor;
  descriptor.name = "tanh_rnn";  // the name model files use: "class": "tanh_rnn"
  descriptor.description =
      "Elman network x+ = tanh(A x + B u + b), y = C x + b_y, deltaISS when ||A||_inf < 1 "
      "(docs/writing-a-plugin.md)";
  registrar.Add<issmpc::RecurrentModel, TanhRnnModel>(std::move(descriptor));
}
