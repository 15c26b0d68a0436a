// The paper's single-layer LSTM (eq. model:lstm, issmpc/lstm.h) behind the model seam, as the `lstm`
// model plugin registers it (model_lstm.h). The state is χ = [x; ξ] (2 n_x); θ is LstmModel's layout; the certificate
// is Props. 1–2 (issmpc/certificate.h) with the δISS residuals r1, r2; the invariant set is the box of eq.
// (model:bound_x) for x and |ξ_j| ≤ σ̄_c^x for ξ (ξ⁺ = σ_g(·) ∘ tanh(x⁺)).
#include <cmath>
#include <utility>

#include "issmpc/certificate.h"
#include "issmpc/error.h"
#include "issmpc/lstm.h"
#include "issmpc/lstm_io.h"
#include "issmpc/lstm_sequence.h"
#include "issmpc/model.h"
#include "issmpc/lstm_control.h"
#include "issmpc/model_lstm.h"
#include "issmpc/plugin.h"
#include "issmpc/text.h"
#include "lstm_horizon.h"

namespace {
using issmpc::LstmModel;
using issmpc::ModelShape;

class LstmSequence final : public issmpc::ModelSequenceEvaluator {
 public:
  explicit LstmSequence(const LstmModel& model) : model_(model) {}

 private:
  double DoMse(const Eigen::MatrixXd& u, const Eigen::MatrixXd& y_target, int washout, const Eigen::VectorXd& chi0,
               Eigen::VectorXd* gradient) override {
    const int n = model_.nx();
    return evaluator_.Mse(model_, u, y_target, washout, chi0.head(n), chi0.tail(n), gradient);
  }
  void DoResiduals(const Eigen::MatrixXd& u, const Eigen::MatrixXd& y_target, int washout, const Eigen::VectorXd& chi0,
                   double* residuals, double* jacobian_row_major) override {
    const int n = model_.nx();
    evaluator_.Residuals(model_, u, y_target, washout, chi0.head(n), chi0.tail(n), residuals, jacobian_row_major);
  }

  const LstmModel& model_;
  issmpc::LstmSequenceEvaluator evaluator_;
};

class LstmModelPlugin final : public issmpc::RecurrentModel {
 public:
  explicit LstmModelPlugin(const issmpc::Options& /*options*/) {}

 private:
  static void CheckSingleLayer(const ModelShape& shape, const std::string& source) {
    if (shape.layers.size() != 1) {
      throw issmpc::InputError(source + ": the lstm model class has one layer, got layers of " +
                               std::to_string(shape.layers.size()) + " (a stack of LSTM layers is its own class)");
    }
  }

 public:
  void Adopt(const ModelShape& shape, LstmModel model) {
    model_ = std::move(model);
    SetSizes(shape, model_.state_dim(), model_.num_params());
  }

 private:
  void DoInitialize(const ModelShape& shape, std::uint64_t seed) override {
    CheckSingleLayer(shape, "model shape");
    Adopt(shape, LstmModel::Random(shape.layers[0], shape.nu, shape.ny, seed));
  }
  void DoLoadWeights(const ModelShape& shape, const std::string& weights_json, const std::string& source) override {
    CheckSingleLayer(shape, source);
    Adopt(shape, issmpc::LstmWeightsFromJson(weights_json, shape.layers[0], shape.nu, shape.ny, source));
  }
  std::string DoWeightsJson() const override { return issmpc::LstmWeightsJson(model_); }
  void DoGetParams(double* theta) const override { model_.GetParams(theta); }
  void DoSetParams(const double* theta) override { model_.SetParams(theta); }
  std::unique_ptr<issmpc::RecurrentModel> DoClone() const override {
    auto copy = std::make_unique<LstmModelPlugin>(issmpc::Options());
    copy->Adopt(shape(), model_);
    return copy;
  }
  void DoStep(const Eigen::Ref<const Eigen::VectorXd>& chi, const Eigen::Ref<const Eigen::VectorXd>& u,
              Eigen::Ref<Eigen::VectorXd> chi_next) const override {
    model_.StepState(chi, u, chi_next);
  }
  void DoStepJacobians(const Eigen::Ref<const Eigen::VectorXd>& chi, const Eigen::Ref<const Eigen::VectorXd>& u,
                       Eigen::Ref<Eigen::VectorXd> chi_next, Eigen::Ref<Eigen::MatrixXd> d_chi,
                       Eigen::Ref<Eigen::MatrixXd> d_u) const override {
    model_.StepJacobians(chi, u, chi_next, d_chi, d_u);
  }
  void DoOutput(const Eigen::Ref<const Eigen::VectorXd>& chi, Eigen::Ref<Eigen::VectorXd> y) const override {
    model_.Output(chi.tail(model_.nx()), y);
  }
  void DoOutputMap(Eigen::MatrixXd* c_chi, Eigen::VectorXd* b_y) const override {
    const int n = model_.nx();
    c_chi->setZero(model_.ny(), 2 * n);
    c_chi->rightCols(n) = model_.C;  // y = C ξ + b_y
    *b_y = model_.b_y;
  }
  std::unique_ptr<issmpc::ModelSequenceEvaluator> DoMakeSequenceEvaluator() const override {
    return std::make_unique<LstmSequence>(model_);
  }
  issmpc::ModelCertificate DoCertify(double u_max) const override {
    const issmpc::LstmCertificate c = issmpc::Certify(model_, u_max);
    issmpc::ModelCertificate out;
    out.u_max = u_max;
    out.iss = c.iss;
    out.delta_iss = c.delta_iss;
    out.residual_names = {"r1", "r2"};
    out.residuals = Eigen::Vector2d(c.r1, c.r2);
    out.json = issmpc::CertificateJson(c, -1);
    out.report = issmpc::CertificateReport(c);
    return out;
  }
  void DoStabilityResiduals(double u_max, double smoothing, Eigen::VectorXd* residuals,
                            Eigen::MatrixXd* gradients) const override {
    double r1 = 0, r2 = 0;
    Eigen::VectorXd g1, g2;
    if (smoothing == 0) {
      issmpc::DeltaIssResidualGradients(model_, u_max, &r1, &r2, gradients ? &g1 : nullptr, gradients ? &g2 : nullptr);
    } else {
      issmpc::SmoothDeltaIssResidualGradients(model_, u_max, smoothing, &r1, &r2, gradients ? &g1 : nullptr,
                                              gradients ? &g2 : nullptr);
    }
    *residuals = Eigen::Vector2d(r1, r2);
    if (gradients) {
      gradients->resize(model_.num_params(), 2);
      gradients->col(0) = g1;
      gradients->col(1) = g2;
    }
  }
  Eigen::VectorXd DoStateBound(double u_max) const override {
    const issmpc::LstmCertificate c = issmpc::Certify(model_, u_max);
    const int n = model_.nx();
    Eigen::VectorXd bound(2 * n);
    bound.head(n).setConstant(c.x_bound);
    bound.tail(n).setConstant(c.sigma_c_x);
    return bound;
  }
  // The paper's draw of the mismatch scenarios' initial states: x_j uniform in ±x̄ (the cell-state
  // bound of the certificate; ±1 when it is not finite) and ξ_j in (−1, 1), the range of o ∘ tanh(x),
  // interleaved (x_0, ξ_0, x_1, ξ_1, …) as the stage has always drawn them.
  void DoSampleInitialState(double u_max, issmpc::Rng* rng, Eigen::Ref<Eigen::VectorXd> chi) const override {
    const issmpc::LstmCertificate c = issmpc::Certify(model_, u_max);
    const double xb = std::isfinite(c.x_bound) && c.x_bound > 0 ? c.x_bound : 1.0;
    const int n = model_.nx();
    for (int j = 0; j < n; ++j) {
      chi[j] = rng->Uniform(-xb, xb);
      chi[n + j] = rng->Uniform(-1.0, 1.0);
    }
  }

  // ---- Control (docs/models.md#control)
  std::string DoClassName() const override { return issmpc::kLstmClass; }
  issmpc::ModelCapabilities DoCapabilities() const override {
    using C = issmpc::ModelCapability;
    return {C::kCertificate, C::kTrainingPenalty, C::kSequenceEvaluator, C::kInvariantBox,
            C::kStacking,    C::kHorizonKernel,   C::kTerminalWeight};
  }
  std::unique_ptr<issmpc::ModelHorizonKernel> DoMakeHorizonKernel(int max_stages) const override {
    return issmpc_lstm_plugin::MakeLstmHorizonKernel(model_, max_stages);
  }
  /// The paper's P of eq. (mpc:P_matrix) from A_δ (Thm 2), diagonal (docs/paper-notes.md#terminal-weight):
  /// ‖Δ‖²_P = p₁‖x − x̄‖² + p₂‖ξ − ξ̄‖² is ‖χ − χ̄‖² weighted by diag(p₁ I, p₂ I). InputError when
  /// ρ(A_δ) ≥ 1.
  issmpc::TerminalWeight DoControlTerminalWeight(const Eigen::MatrixXd& /*Q*/, double q) const override {
    return issmpc::ComputeTerminalWeight(issmpc::Certify(model_).A_delta, q).OnState(model_.nx());
  }
  issmpc::ModelDescription DoDescription() const override {
    issmpc::ModelDescription d;
    d.label = "LSTM";  // as the paper pipeline's messages always named it
    d.state = "χ = [x; ξ], 2 n_x with n_x = " + std::to_string(model_.nx());
    d.certificate_use =
        "the MPC's terminal weight (docs/paper-notes.md#terminal-weight) and the observer theory need ρ(A_δ) < 1";
    for (const char* part : {"x", "xi"}) {  // χ = [x; ξ]
      for (int j = 0; j < model_.nx(); ++j) d.state_names.push_back(part + std::to_string(j + 1));
    }
    return d;
  }

  LstmModel model_;

  // ---- Training init --------------------------------------------------------------------------
  // The paper pipeline's first weights: uniform in [−0.5, 0.5] (C too, b_y = 0), then the gates'
  // W, U, b shrunk by 0.85 until r1, r2 < −ε (Prop. 2 with clearance); C is kept.
  void DoInitializeForTraining(const ModelShape& shape, std::uint64_t seed, double u_max, double clearance) override {
    CheckSingleLayer(shape, "model shape");
    LstmModel m = LstmModel::Random(shape.layers[0], shape.nu, shape.ny, seed, 0.5);
    for (int k = 0; k < 60; ++k) {
      const issmpc::LstmCertificate c = issmpc::Certify(m, u_max);
      if (c.r1 < -clearance && c.r2 < -clearance) break;
      m.W *= 0.85;
      m.U *= 0.85;
      m.b *= 0.85;
    }
    Adopt(shape, std::move(m));
  }

  // ---- Stacking (model.h): a layer of a deep network (issmpc/stacked_model.h) --------------------
  StackingInfo DoStacking() const override {
    return {model_.nx(), model_.nx(), model_.offset_C()};  // the layer above is fed ξ⁺; θ's step part is W, U, b
  }
  void DoStepVjp(const Eigen::Ref<const Eigen::VectorXd>& chi, const Eigen::Ref<const Eigen::VectorXd>& u,
                 const Eigen::Ref<const Eigen::VectorXd>& lambda, Eigen::Ref<Eigen::VectorXd> grad_theta,
                 Eigen::Ref<Eigen::VectorXd> lambda_chi, Eigen::Ref<Eigen::VectorXd> lambda_u) const override {
    model_.StepVjp(chi, u, lambda, grad_theta, lambda_chi, lambda_u);
  }
};

}  // namespace

namespace issmpc {

std::unique_ptr<RecurrentModel> MakeLstmRecurrentModel(const LstmModel& model) {
  auto m = std::make_unique<LstmModelPlugin>(Options());
  m->Adopt(ModelShape{model.nu(), model.ny(), {model.nx()}}, model);
  return m;
}

PluginDescriptor LstmPluginDescriptor() {
  PluginDescriptor descriptor;
  descriptor.category = RecurrentModel::kCategory;
  descriptor.name = kLstmClass;
  descriptor.description =
      "The paper's single-layer LSTM (eq. model:lstm), state chi = [x; xi], certified by Props. 1-2 (residuals r1, r2)";
  return descriptor;
}

PluginFactory LstmPluginFactory() {
  return [](const Options& o) -> std::unique_ptr<PluginObject> { return std::make_unique<LstmModelPlugin>(o); };
}

}  // namespace issmpc
