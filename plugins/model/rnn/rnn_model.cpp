// The `rnn` model plugin: the Elman network x⁺ = tanh(W u + U x + b), y = C x + b_y of
// docs/models.md#rnn behind the model seam (issmpc/model.h). This file is the seam's wiring only, in
// the blocks of the seam (the core, the sequence evaluator, the certificate and its penalty, the
// invariant box, the training initialisation, stacking, control); the mathematics is in
// rnn_network.h (step, Jacobians), rnn_certificate.h (‖U‖∞ < 1 and its residual), rnn_sequence.h
// (back-propagation through time, forward sensitivities) and rnn_weights.h (the file's "weights").
// The state is χ = x (n_x); θ is RnnNetwork's layout; the invariant set is the unit box.
#include <algorithm>
#include <memory>
#include <string>
#include <utility>

#include "issmpc/error.h"
#include "issmpc/model.h"
#include "issmpc/plugin.h"
#include "rnn_certificate.h"
#include "rnn_network.h"
#include "rnn_sequence.h"
#include "rnn_weights.h"

namespace {
using issmpc::ModelShape;
using issmpc_rnn::RnnNetwork;

class RnnSequence final : public issmpc::ModelSequenceEvaluator {
 public:
  explicit RnnSequence(const RnnNetwork& network) : network_(network) {}

 private:
  double DoMse(const Eigen::MatrixXd& u, const Eigen::MatrixXd& y_target, int washout, const Eigen::VectorXd& chi0,
               Eigen::VectorXd* gradient) override {
    return evaluator_.Mse(network_, u, y_target, washout, chi0, gradient);
  }
  void DoResiduals(const Eigen::MatrixXd& u, const Eigen::MatrixXd& y_target, int washout, const Eigen::VectorXd& chi0,
                   double* residuals, double* jacobian_row_major) override {
    evaluator_.Residuals(network_, u, y_target, washout, chi0, residuals, jacobian_row_major);
  }

  const RnnNetwork& network_;
  issmpc_rnn::RnnSequenceEvaluator evaluator_;
};

class RnnModelPlugin final : public issmpc::RecurrentModel {
 public:
  explicit RnnModelPlugin(const issmpc::Options& /*options*/) {}

 private:
  // ---- Core: shape, θ, file, step, output ---------------------------------------------------------
  static void CheckSingleLayer(const ModelShape& shape, const std::string& source) {
    if (shape.layers.size() != 1) {
      throw issmpc::InputError(source + ": the rnn model class has one layer (layers: [n_x]), got layers of " +
                               std::to_string(shape.layers.size()));
    }
  }
  void Adopt(const ModelShape& shape, RnnNetwork network) {
    network_ = std::move(network);
    SetSizes(shape, network_.nx(), network_.num_params());
  }
  void DoInitialize(const ModelShape& shape, std::uint64_t seed) override {
    CheckSingleLayer(shape, "model shape");
    Adopt(shape, RnnNetwork::Random(shape.layers[0], shape.nu, shape.ny, seed));
  }
  void DoLoadWeights(const ModelShape& shape, const std::string& weights_json, const std::string& source) override {
    CheckSingleLayer(shape, source);
    Adopt(shape, issmpc_rnn::RnnFromWeightsJson(weights_json, shape.layers[0], shape.nu, shape.ny, source));
  }
  std::string DoWeightsJson() const override { return issmpc_rnn::RnnWeightsJson(network_); }
  void DoGetParams(double* theta) const override { network_.GetParams(theta); }
  void DoSetParams(const double* theta) override { network_.SetParams(theta); }
  std::unique_ptr<issmpc::RecurrentModel> DoClone() const override {
    auto copy = std::make_unique<RnnModelPlugin>(issmpc::Options());
    copy->Adopt(shape(), network_);
    return copy;
  }
  void DoStep(const Eigen::Ref<const Eigen::VectorXd>& chi, const Eigen::Ref<const Eigen::VectorXd>& u,
              Eigen::Ref<Eigen::VectorXd> chi_next) const override {
    network_.Step(chi, u, chi_next);
  }
  void DoStepJacobians(const Eigen::Ref<const Eigen::VectorXd>& chi, const Eigen::Ref<const Eigen::VectorXd>& u,
                       Eigen::Ref<Eigen::VectorXd> chi_next, Eigen::Ref<Eigen::MatrixXd> d_chi,
                       Eigen::Ref<Eigen::MatrixXd> d_u) const override {
    network_.StepJacobians(chi, u, chi_next, d_chi, d_u);
  }
  void DoOutput(const Eigen::Ref<const Eigen::VectorXd>& chi, Eigen::Ref<Eigen::VectorXd> y) const override {
    network_.Output(chi, y);
  }
  void DoOutputMap(Eigen::MatrixXd* c_chi, Eigen::VectorXd* b_y) const override {
    *c_chi = network_.C;  // y = C x + b_y
    *b_y = network_.b_y;
  }

  // ---- Sequence evaluator (trainers) ---------------------------------------------------------------
  std::unique_ptr<issmpc::ModelSequenceEvaluator> DoMakeSequenceEvaluator() const override {
    return std::make_unique<RnnSequence>(network_);
  }

  // ---- Certificate and its training penalty (docs/models.md#rnn-certificate, #rnn-penalty) --------
  issmpc::ModelCertificate DoCertify(double u_max) const override {
    const issmpc_rnn::RnnCertificate c = issmpc_rnn::CertifyRnn(network_);
    issmpc::ModelCertificate out;
    out.u_max = u_max;  // the condition holds for every input bound
    out.iss = c.iss;
    out.delta_iss = c.delta_iss;
    out.residual_names = {"nu_delta_iss"};
    out.residuals = Eigen::VectorXd::Constant(1, c.residual);
    out.json = issmpc_rnn::RnnCertificateJson(c, u_max);
    return out;
  }
  void DoStabilityResiduals(double /*u_max*/, double smoothing, Eigen::VectorXd* residuals,
                            Eigen::MatrixXd* gradients) const override {
    Eigen::MatrixXd d_U;
    *residuals =
        Eigen::VectorXd::Constant(1, issmpc_rnn::RnnResidual(network_.U, smoothing, gradients ? &d_U : nullptr));
    if (gradients == nullptr) return;
    gradients->setZero(network_.num_params(), 1);  // ν depends on U only
    Eigen::Map<Eigen::MatrixXd>(gradients->data() + network_.offset_U(), network_.nx(), network_.nx()) = d_U;
  }

  // ---- Invariant box: tanh maps into (−1, 1) ---------------------------------------------------------
  Eigen::VectorXd DoStateBound(double /*u_max*/) const override { return Eigen::VectorXd::Ones(network_.nx()); }

  // ---- Training init: Initialize's draw, then U scaled down to ‖U‖∞ = 0.85 (1 − ε) when it is
  // larger, so that training starts certified with the clearance ε (ν = −ε at ‖U‖∞ = 1 − ε; 0.85 is
  // the other classes' shrink factor); W, b, C are kept.
  void DoInitializeForTraining(const ModelShape& shape, std::uint64_t seed, double /*u_max*/,
                               double clearance) override {
    CheckSingleLayer(shape, "model shape");
    RnnNetwork n = RnnNetwork::Random(shape.layers[0], shape.nu, shape.ny, seed);
    const double target = std::max(0.0, 0.85 * (1.0 - clearance));
    const double norm = issmpc_rnn::CertifyRnn(n).norm_U_inf;
    if (norm > target) n.U *= target / norm;
    Adopt(shape, std::move(n));
  }

  // ---- Stacking: a layer of a deep network (issmpc/stacked_model.h) ----------------------------------
  StackingInfo DoStacking() const override {
    return {0, network_.nx(), network_.offset_C()};  // the layer above is fed x⁺; the step's θ is W, U, b
  }
  void DoStepVjp(const Eigen::Ref<const Eigen::VectorXd>& chi, const Eigen::Ref<const Eigen::VectorXd>& u,
                 const Eigen::Ref<const Eigen::VectorXd>& lambda, Eigen::Ref<Eigen::VectorXd> grad_theta,
                 Eigen::Ref<Eigen::VectorXd> lambda_chi, Eigen::Ref<Eigen::VectorXd> lambda_u) const override {
    network_.StepVjp(chi, u, lambda, grad_theta, lambda_chi, lambda_u);
  }

  // ---- Control (docs/models.md#control): the generic horizon kernel (Gauss–Newton MPC) and the
  // framework's default terminal ingredient
  std::string DoClassName() const override { return "rnn"; }
  /// What it offers beyond the core: the certificate ν = ‖U‖∞ − 1 and its penalty, the sequence
  /// evaluator, the box ‖x‖∞ ≤ 1 and the stacking hooks; the MPC takes the generic kernel
  /// (Gauss–Newton) and the default terminal ingredient.
  issmpc::ModelCapabilities DoCapabilities() const override {
    using C = issmpc::ModelCapability;
    return {C::kCertificate, C::kTrainingPenalty, C::kSequenceEvaluator, C::kInvariantBox, C::kStacking};
  }

  RnnNetwork network_;
};

}  // namespace

ISSMPC_PLUGIN_ENTRY(registrar) {
  issmpc::PluginDescriptor descriptor;
  descriptor.name = "rnn";
  descriptor.description =
      "Elman network x+ = tanh(W u + U x + b), y = C x + b_y (docs/models.md#rnn), state chi = x in the unit box, "
      "deltaISS when ||U||_inf < 1 (residual nu_delta_iss)";
  registrar.Add<issmpc::RecurrentModel, RnnModelPlugin>(std::move(descriptor));
}
