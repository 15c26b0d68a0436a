// The `gru` model plugin: the single-layer state-space GRU of docs/models.md (issmpc/gru.h) behind
// the model seam. The state is χ = x (n_x); θ is GruModel's layout; the certificate is the ISS and
// δISS conditions of docs/models.md (residuals nu_iss and nu_delta_iss; the δISS one is what the
// training penalty drives below −ε); the invariant set is the unit box ‖x‖∞ ≤ 1.
//
// Weights in the model file: {"W_z", "W_f", "W_r": n_x rows of n_u, "U_z", "U_f", "U_r": n_x rows of
// n_x, "b_z", "b_f", "b_r": n_x numbers, "C": n_y rows of n_x, "b_y": n_y numbers}.
#include <cmath>
#include <string>
#include <utility>

#include <nlohmann/json.hpp>

#include "issmpc/error.h"
#include "issmpc/gru.h"
#include "issmpc/gru_certificate.h"
#include "issmpc/gru_sequence.h"
#include "issmpc/model.h"
#include "issmpc/model_weights.h"
#include "issmpc/plugin.h"

namespace {
using issmpc::GruModel;
using issmpc::InputError;
using issmpc::ModelShape;
using nlohmann::json;

const char* const kGateNames[3] = {"z", "f", "r"};  // GruGate order

/// The class's "weights" object (docs/models.md#gru): gates z, f, r, then the output map.
GruModel GruFromJson(const std::string& text, const ModelShape& shape, const std::string& source) {
  const issmpc::WeightsReader w(text, source);
  const int n = shape.layers[0], nu = shape.nu, ny = shape.ny;
  GruModel m(n, nu, ny);
  for (int g = 0; g < 3; ++g) {
    const auto gate = static_cast<issmpc::GruGate>(g);
    m.Wg(gate) = w.Matrix(std::string("W_") + kGateNames[g], n, nu);
    m.Ug(gate) = w.Matrix(std::string("U_") + kGateNames[g], n, n);
    m.bg(gate) = w.Vector(std::string("b_") + kGateNames[g], n);
  }
  m.C = w.Matrix("C", ny, n);
  m.b_y = w.Vector("b_y", ny);
  return m;
}

class GruSequence final : public issmpc::ModelSequenceEvaluator {
 public:
  explicit GruSequence(const GruModel& model) : model_(model) {}

 private:
  double DoMse(const Eigen::MatrixXd& u, const Eigen::MatrixXd& y_target, int washout, const Eigen::VectorXd& chi0,
               Eigen::VectorXd* gradient) override {
    return evaluator_.Mse(model_, u, y_target, washout, chi0, gradient);
  }
  void DoResiduals(const Eigen::MatrixXd& u, const Eigen::MatrixXd& y_target, int washout, const Eigen::VectorXd& chi0,
                   double* residuals, double* jacobian_row_major) override {
    evaluator_.Residuals(model_, u, y_target, washout, chi0, residuals, jacobian_row_major);
  }

  const GruModel& model_;
  issmpc::GruSequenceEvaluator evaluator_;
};

class GruModelPlugin final : public issmpc::RecurrentModel {
 public:
  explicit GruModelPlugin(const issmpc::Options& /*options*/) {}

 private:
  static void CheckSingleLayer(const ModelShape& shape, const std::string& source) {
    if (shape.layers.size() != 1) {
      throw InputError(source + ": the gru model class has one layer, got layers of " +
                       std::to_string(shape.layers.size()) + " (a stack of GRU layers is its own class)");
    }
  }
  void Adopt(const ModelShape& shape, GruModel model) {
    model_ = std::move(model);
    SetSizes(shape, model_.state_dim(), model_.num_params());
  }
  void DoInitialize(const ModelShape& shape, std::uint64_t seed) override {
    CheckSingleLayer(shape, "model shape");
    Adopt(shape, GruModel::Random(shape.layers[0], shape.nu, shape.ny, seed));
  }
  void DoLoadWeights(const ModelShape& shape, const std::string& weights_json, const std::string& source) override {
    CheckSingleLayer(shape, source);
    Adopt(shape, GruFromJson(weights_json, shape, source));
  }
  std::string DoWeightsJson() const override {
    issmpc::WeightsWriter w;
    for (int g = 0; g < 3; ++g) {
      const auto gate = static_cast<issmpc::GruGate>(g);
      w.Matrix(std::string("W_") + kGateNames[g], model_.Wg(gate));
      w.Matrix(std::string("U_") + kGateNames[g], model_.Ug(gate));
      w.Vector(std::string("b_") + kGateNames[g], model_.bg(gate));
    }
    w.Matrix("C", model_.C);
    w.Vector("b_y", model_.b_y);
    return w.Json();
  }
  void DoGetParams(double* theta) const override { model_.GetParams(theta); }
  void DoSetParams(const double* theta) override { model_.SetParams(theta); }
  std::unique_ptr<issmpc::RecurrentModel> DoClone() const override {
    auto copy = std::make_unique<GruModelPlugin>(issmpc::Options());
    copy->Adopt(shape(), model_);
    return copy;
  }
  void DoStep(const Eigen::Ref<const Eigen::VectorXd>& chi, const Eigen::Ref<const Eigen::VectorXd>& u,
              Eigen::Ref<Eigen::VectorXd> chi_next) const override {
    model_.Step(chi, u, chi_next);
  }
  void DoStepJacobians(const Eigen::Ref<const Eigen::VectorXd>& chi, const Eigen::Ref<const Eigen::VectorXd>& u,
                       Eigen::Ref<Eigen::VectorXd> chi_next, Eigen::Ref<Eigen::MatrixXd> d_chi,
                       Eigen::Ref<Eigen::MatrixXd> d_u) const override {
    model_.StepJacobians(chi, u, chi_next, d_chi, d_u);
  }
  void DoOutput(const Eigen::Ref<const Eigen::VectorXd>& chi, Eigen::Ref<Eigen::VectorXd> y) const override {
    model_.Output(chi, y);
  }
  void DoOutputMap(Eigen::MatrixXd* c_chi, Eigen::VectorXd* b_y) const override {
    *c_chi = model_.C;  // y = C x + b_y
    *b_y = model_.b_y;
  }
  std::unique_ptr<issmpc::ModelSequenceEvaluator> DoMakeSequenceEvaluator() const override {
    return std::make_unique<GruSequence>(model_);
  }
  issmpc::ModelCertificate DoCertify(double u_max) const override {
    const issmpc::GruCertificate c = issmpc::CertifyGru(model_, u_max);
    const issmpc::GruBounds& b = c.bounds;
    issmpc::ModelCertificate out;
    out.u_max = u_max;
    out.iss = c.iss;
    out.delta_iss = c.delta_iss;
    out.residual_names = {"nu_delta_iss"};
    out.residuals = Eigen::VectorXd::Constant(1, c.delta_iss_residual);
    out.json = json{{"u_max", u_max},
                    {"sigma_z", b.sigma_z},
                    {"sigma_f", b.sigma_f},
                    {"phi_r", b.phi_r},
                    {"norm_U_z", b.norm_U_z},
                    {"norm_U_f", b.norm_U_f},
                    {"norm_U_r", b.norm_U_r},
                    {"iss_residual", c.iss_residual},
                    {"iss", c.iss},
                    {"delta_iss_residual", c.delta_iss_residual},
                    {"delta_iss", c.delta_iss},
                    {"x_bound", c.x_bound}}
                   .dump();
    return out;
  }
  void DoStabilityResiduals(double u_max, double smoothing, Eigen::VectorXd* residuals,
                            Eigen::MatrixXd* gradients) const override {
    double nu_iss = 0, nu_diss = 0;
    Eigen::VectorXd grad;
    if (smoothing == 0) {
      issmpc::GruResidualGradients(model_, u_max, &nu_iss, &nu_diss, nullptr, gradients ? &grad : nullptr);
    } else {
      issmpc::SmoothGruResidualGradients(model_, u_max, smoothing, &nu_iss, &nu_diss, nullptr,
                                         gradients ? &grad : nullptr);
    }
    *residuals = Eigen::VectorXd::Constant(1, nu_diss);
    if (gradients) *gradients = grad;
  }
  Eigen::VectorXd DoStateBound(double /*u_max*/) const override {
    return Eigen::VectorXd::Ones(model_.state_dim());  // x⁺ = z ∘ x + (1 − z) ∘ r with r ∈ (−1, 1)
  }

  // ---- Control (docs/models.md#control): the generic horizon kernel (Gauss–Newton MPC) and the
  // framework's default terminal ingredient
  std::string DoClassName() const override { return "gru"; }
  issmpc::ModelCapabilities DoCapabilities() const override {
    using C = issmpc::ModelCapability;  // the MPC uses the generic kernel and the default terminal ingredient
    return {C::kCertificate, C::kTrainingPenalty, C::kSequenceEvaluator, C::kInvariantBox, C::kStacking};
  }

  GruModel model_;

  // ---- Training init --------------------------------------------------------------------------
  // Initialize's draw (uniform in [−1/√n_x, 1/√n_x], b_y = 0), then the gates' W, U, b shrunk by
  // 0.85 until ν_δISS < −ε (docs/models.md#gru-certificate with clearance); C is kept.
  void DoInitializeForTraining(const ModelShape& shape, std::uint64_t seed, double u_max, double clearance) override {
    CheckSingleLayer(shape, "model shape");
    GruModel m = GruModel::Random(shape.layers[0], shape.nu, shape.ny, seed);
    for (int k = 0; k < 60; ++k) {
      if (issmpc::CertifyGru(m, u_max).delta_iss_residual < -clearance) break;
      m.W *= 0.85;
      m.U *= 0.85;
      m.b *= 0.85;
    }
    Adopt(shape, std::move(m));
  }

  // ---- Stacking (model.h): a layer of a deep network (issmpc/stacked_model.h) --------------------
  StackingInfo DoStacking() const override {
    return {0, model_.nx(), model_.offset_C()};  // the layer above is fed x⁺; θ's step part is W, U, b
  }
  void DoStepVjp(const Eigen::Ref<const Eigen::VectorXd>& chi, const Eigen::Ref<const Eigen::VectorXd>& u,
                 const Eigen::Ref<const Eigen::VectorXd>& lambda, Eigen::Ref<Eigen::VectorXd> grad_theta,
                 Eigen::Ref<Eigen::VectorXd> lambda_chi, Eigen::Ref<Eigen::VectorXd> lambda_u) const override {
    model_.StepVjp(chi, u, lambda, grad_theta, lambda_chi, lambda_u);
  }
};

}  // namespace

ISSMPC_PLUGIN_ENTRY(registrar) {
  issmpc::PluginDescriptor descriptor;
  descriptor.name = "gru";
  descriptor.description =
      "State-space GRU (docs/models.md), state chi = x in the unit box, certified by its ISS / deltaISS conditions "
      "(residual nu_delta_iss)";
  registrar.Add<issmpc::RecurrentModel, GruModelPlugin>(std::move(descriptor));
}
