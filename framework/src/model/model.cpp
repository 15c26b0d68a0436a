// RecurrentModel (model.h): the non-virtual entries of the model seam. They check what the caller
// passes (sizes, finiteness of the smoothing) and call the class's Do… functions; a wrong size is API
// misuse (std::invalid_argument), never a silent out-of-bounds access in a plugin.
#include "issmpc/model.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <vector>

#include "generic_horizon_kernel.h"
#include "issmpc/error.h"

namespace issmpc {
namespace {

void CheckSize(const char* function, const char* what, Eigen::Index got, int want) {
  if (got != want) {
    throw std::invalid_argument(std::string("RecurrentModel::") + function + ": " + what + " has " +
                                std::to_string(got) + " entries; expected " + std::to_string(want));
  }
}

void CheckShape(const char* function, const char* what, const Eigen::Ref<Eigen::MatrixXd>& m, int rows, int cols) {
  if (m.rows() != rows || m.cols() != cols) {
    throw std::invalid_argument(std::string("RecurrentModel::") + function + ": " + what + " is " +
                                std::to_string(m.rows()) + " × " + std::to_string(m.cols()) + "; expected " +
                                std::to_string(rows) + " × " + std::to_string(cols));
  }
}

}  // namespace

std::string ModelShape::Validate() const {
  if (nu < 1 || nu > 100) return "n_u = " + std::to_string(nu) + " must be >= 1 and <= 100";
  if (ny < 1 || ny > 100) return "n_y = " + std::to_string(ny) + " must be >= 1 and <= 100";
  if (layers.empty() || layers.size() > 8) {
    return "layers must list 1 to 8 layer sizes, got " + std::to_string(layers.size());
  }
  for (std::size_t l = 0; l < layers.size(); ++l) {
    if (layers[l] < 1 || layers[l] > 1000) {
      return "layer " + std::to_string(l + 1) + " has " + std::to_string(layers[l]) + " states; allowed: 1 to 1000";
    }
  }
  return "";
}

void RecurrentModel::SetSizes(const ModelShape& shape, int state_dim, int num_params) {
  shape_ = shape;
  state_dim_ = state_dim;
  num_params_ = num_params;
}

void RecurrentModel::Initialize(const ModelShape& shape, std::uint64_t seed) {
  const std::string problem = shape.Validate();
  if (!problem.empty()) throw InputError("model shape: " + problem);
  DoInitialize(shape, seed);
}

void RecurrentModel::LoadWeights(const ModelShape& shape, const std::string& weights_json, const std::string& source) {
  const std::string problem = shape.Validate();
  if (!problem.empty()) throw InputError(source + ": " + problem);
  DoLoadWeights(shape, weights_json, source);
}

std::string RecurrentModel::WeightsJson() const { return DoWeightsJson(); }

void RecurrentModel::GetParams(Eigen::Ref<Eigen::VectorXd> theta) const {
  CheckSize("GetParams", "θ", theta.size(), num_params_);
  DoGetParams(theta.data());
}

void RecurrentModel::SetParams(const Eigen::Ref<const Eigen::VectorXd>& theta) {
  CheckSize("SetParams", "θ", theta.size(), num_params_);
  DoSetParams(theta.data());
}

bool RecurrentModel::AllFinite() const {
  Eigen::VectorXd theta(num_params_);
  DoGetParams(theta.data());
  return theta.allFinite();
}

std::unique_ptr<RecurrentModel> RecurrentModel::Clone() const {
  std::unique_ptr<RecurrentModel> copy = DoClone();
  if (!copy) throw std::logic_error("RecurrentModel::Clone: the model class returned none");
  return copy;
}

// NOLINTBEGIN(performance-unnecessary-value-param): an Eigen::Ref is a view, passed on by value as
// Eigen documents it (the class writes through it).
void RecurrentModel::Step(const Eigen::Ref<const Eigen::VectorXd>& chi, const Eigen::Ref<const Eigen::VectorXd>& u,
                          Eigen::Ref<Eigen::VectorXd> chi_next) const {
  CheckSize("Step", "χ", chi.size(), state_dim_);
  CheckSize("Step", "u", u.size(), shape_.nu);
  CheckSize("Step", "χ⁺", chi_next.size(), state_dim_);
  DoStep(chi, u, chi_next);
}

void RecurrentModel::StepJacobians(const Eigen::Ref<const Eigen::VectorXd>& chi,
                                   const Eigen::Ref<const Eigen::VectorXd>& u, Eigen::Ref<Eigen::VectorXd> chi_next,
                                   Eigen::Ref<Eigen::MatrixXd> d_chi, Eigen::Ref<Eigen::MatrixXd> d_u) const {
  CheckSize("StepJacobians", "χ", chi.size(), state_dim_);
  CheckSize("StepJacobians", "u", u.size(), shape_.nu);
  CheckSize("StepJacobians", "χ⁺", chi_next.size(), state_dim_);
  CheckShape("StepJacobians", "∂χ⁺/∂χ", d_chi, state_dim_, state_dim_);
  CheckShape("StepJacobians", "∂χ⁺/∂u", d_u, state_dim_, shape_.nu);
  DoStepJacobians(chi, u, chi_next, d_chi, d_u);
}

void RecurrentModel::Output(const Eigen::Ref<const Eigen::VectorXd>& chi, Eigen::Ref<Eigen::VectorXd> y) const {
  CheckSize("Output", "χ", chi.size(), state_dim_);
  CheckSize("Output", "y", y.size(), shape_.ny);
  DoOutput(chi, y);
}

// NOLINTEND(performance-unnecessary-value-param)

void RecurrentModel::OutputMap(Eigen::MatrixXd* c_chi, Eigen::VectorXd* b_y) const {
  if (c_chi == nullptr || b_y == nullptr) throw std::invalid_argument("RecurrentModel::OutputMap: null output");
  DoOutputMap(c_chi, b_y);
}

Eigen::MatrixXd RecurrentModel::Simulate(const Eigen::MatrixXd& u, const Eigen::VectorXd& chi0) const {
  if (u.cols() != shape_.nu) {
    throw std::invalid_argument("RecurrentModel::Simulate: u has " + std::to_string(u.cols()) +
                                " columns; expected n_u = " + std::to_string(shape_.nu));
  }
  CheckSize("Simulate", "χ0", chi0.size(), state_dim_);
  Eigen::MatrixXd y(u.rows(), shape_.ny);
  Eigen::VectorXd chi = chi0, yk(shape_.ny), uk(shape_.nu);
  for (Eigen::Index k = 0; k < u.rows(); ++k) {
    DoOutput(chi, yk);
    y.row(k) = yk.transpose();
    uk = u.row(k).transpose();
    DoStep(chi, uk, chi);
  }
  return y;
}

std::unique_ptr<ModelSequenceEvaluator> RecurrentModel::MakeSequenceEvaluator() const {
  Require(ModelCapability::kSequenceEvaluator, "MakeSequenceEvaluator");
  std::unique_ptr<ModelSequenceEvaluator> e = DoMakeSequenceEvaluator();
  if (!e) throw std::logic_error("RecurrentModel::MakeSequenceEvaluator: the model class returned none");
  e->nu_ = shape_.nu;
  e->ny_ = shape_.ny;
  e->state_dim_ = state_dim_;
  e->num_params_ = num_params_;
  return e;
}

void ModelSequenceEvaluator::Check(const char* function, const Eigen::MatrixXd& u, const Eigen::MatrixXd& y_target,
                                   int washout, const Eigen::VectorXd& chi0) const {
  const std::string where = std::string("ModelSequenceEvaluator::") + function + ": ";
  if (u.cols() != nu_ || y_target.cols() != ny_ || u.rows() != y_target.rows()) {
    throw std::invalid_argument(where + "u is " + std::to_string(u.rows()) + " × " + std::to_string(u.cols()) +
                                " and y_target " + std::to_string(y_target.rows()) + " × " +
                                std::to_string(y_target.cols()) + "; expected T × n_u = " + std::to_string(nu_) +
                                " and T × n_y = " + std::to_string(ny_));
  }
  if (washout < 0 || washout >= u.rows()) {
    throw std::invalid_argument(where + "washout " + std::to_string(washout) +
                                " must be >= 0 and < T = " + std::to_string(u.rows()));
  }
  CheckSize(function, "χ0", chi0.size(), state_dim_);
}

double ModelSequenceEvaluator::Mse(const Eigen::MatrixXd& u, const Eigen::MatrixXd& y_target, int washout,
                                   const Eigen::VectorXd& chi0, Eigen::VectorXd* gradient) {
  Check("Mse", u, y_target, washout, chi0);
  if (gradient != nullptr) CheckSize("Mse", "the gradient", gradient->size(), num_params_);
  return DoMse(u, y_target, washout, chi0, gradient);
}

void ModelSequenceEvaluator::Residuals(const Eigen::MatrixXd& u, const Eigen::MatrixXd& y_target, int washout,
                                       const Eigen::VectorXd& chi0, double* residuals, double* jacobian_row_major) {
  Check("Residuals", u, y_target, washout, chi0);
  if (residuals == nullptr) throw std::invalid_argument("ModelSequenceEvaluator::Residuals: null residuals");
  DoResiduals(u, y_target, washout, chi0, residuals, jacobian_row_major);
}

ModelCertificate RecurrentModel::Certify(double u_max) const {
  if (!(u_max > 0) || !std::isfinite(u_max)) {
    throw std::invalid_argument("RecurrentModel::Certify: u_max must be finite and > 0");
  }
  Require(ModelCapability::kCertificate, "Certify");
  ModelCertificate c = DoCertify(u_max);
  if (c.residual_names.size() != static_cast<std::size_t>(c.residuals.size())) {
    throw std::logic_error("RecurrentModel::Certify: the model class gave " + std::to_string(c.residuals.size()) +
                           " residuals but " + std::to_string(c.residual_names.size()) + " names");
  }
  return c;
}

void RecurrentModel::StabilityResiduals(double u_max, double smoothing, Eigen::VectorXd* residuals,
                                        Eigen::MatrixXd* gradients) const {
  if (!(u_max > 0) || !std::isfinite(u_max)) {
    throw std::invalid_argument("RecurrentModel::StabilityResiduals: u_max must be finite and > 0");
  }
  if (!(smoothing >= 0) || !std::isfinite(smoothing)) {
    throw std::invalid_argument("RecurrentModel::StabilityResiduals: the smoothing must be finite and >= 0");
  }
  if (residuals == nullptr) throw std::invalid_argument("RecurrentModel::StabilityResiduals: null residuals");
  Require(ModelCapability::kTrainingPenalty, "StabilityResiduals");
  DoStabilityResiduals(u_max, smoothing, residuals, gradients);
}

Eigen::VectorXd RecurrentModel::StateBound(double u_max) const {
  if (!(u_max > 0) || !std::isfinite(u_max)) {
    throw std::invalid_argument("RecurrentModel::StateBound: u_max must be finite and > 0");
  }
  Require(ModelCapability::kInvariantBox, "StateBound");
  return DoStateBound(u_max);
}

// NOLINTNEXTLINE(performance-unnecessary-value-param): an Eigen::Ref view, passed on (the class writes through it)
void RecurrentModel::SampleInitialState(double u_max, Rng* rng, Eigen::Ref<Eigen::VectorXd> chi) const {
  if (rng == nullptr) throw std::invalid_argument("RecurrentModel::SampleInitialState: rng is null");
  CheckSize("SampleInitialState", "χ", chi.size(), state_dim_);
  if (!(u_max > 0) || !std::isfinite(u_max)) {
    throw std::invalid_argument("RecurrentModel::SampleInitialState: u_max must be finite and > 0");
  }
  Require(ModelCapability::kInvariantBox, "SampleInitialState");
  DoSampleInitialState(u_max, rng, chi);
}

void RecurrentModel::DoSampleInitialState(double u_max, Rng* rng, Eigen::Ref<Eigen::VectorXd> chi) const {
  const Eigen::VectorXd bound = DoStateBound(u_max);
  for (Eigen::Index j = 0; j < chi.size(); ++j) {
    if (!std::isfinite(bound[j]) || !(bound[j] > 0)) {
      throw InputError("the model's invariant box has entry " + std::to_string(j) + " = " + std::to_string(bound[j]) +
                       ": random initial states need a finite, positive bound for every state");
    }
    chi[j] = rng->Uniform(-bound[j], bound[j]);
  }
}

// ---- Training init ------------------------------------------------------------------------------

void RecurrentModel::InitializeForTraining(const ModelShape& shape, std::uint64_t seed, double u_max,
                                           double clearance) {
  if (!(u_max > 0) || !std::isfinite(u_max)) {
    throw std::invalid_argument("RecurrentModel::InitializeForTraining: u_max must be finite and > 0");
  }
  if (!(clearance >= 0) || !std::isfinite(clearance)) {
    throw std::invalid_argument("RecurrentModel::InitializeForTraining: the clearance must be finite and >= 0");
  }
  const std::string problem = shape.Validate();
  if (!problem.empty()) throw InputError("model shape: " + problem);
  Require(ModelCapability::kCertificate, "InitializeForTraining");
  DoInitializeForTraining(shape, seed, u_max, clearance);
}

void RecurrentModel::DoInitializeForTraining(const ModelShape& shape, std::uint64_t seed, double u_max,
                                             double clearance) {
  // The generic rule: shrinking every weight moves each gate's argument bound towards 0, where the
  // certificates of docs/models.md hold (their residuals tend to −1).
  Initialize(shape, seed);
  Eigen::VectorXd theta(num_params_);
  for (int k = 0; k < 60; ++k) {
    if ((Certify(u_max).residuals.array() < -clearance).all()) break;
    GetParams(theta);
    theta *= 0.85;
    SetParams(theta);
  }
}

// ---- Stacking (model.h) -------------------------------------------------------------------------

RecurrentModel::StackingInfo RecurrentModel::Stacking() const {
  Require(ModelCapability::kStacking, "Stacking");
  const StackingInfo s = DoStacking();
  if (s.feed_size < 1 || s.feed_offset < 0 || s.feed_offset + s.feed_size > state_dim_ || s.num_step_params < 0 ||
      s.num_step_params > num_params_) {
    throw std::logic_error("RecurrentModel::Stacking: the model class feeds χ[" + std::to_string(s.feed_offset) +
                           ", +" + std::to_string(s.feed_size) + ") with " + std::to_string(s.num_step_params) +
                           " step parameters, outside its state (" + std::to_string(state_dim_) + ") or θ (" +
                           std::to_string(num_params_) + ")");
  }
  return s;
}

// NOLINTBEGIN(performance-unnecessary-value-param): Eigen::Ref views, passed on by value
void RecurrentModel::StepVjp(const Eigen::Ref<const Eigen::VectorXd>& chi, const Eigen::Ref<const Eigen::VectorXd>& u,
                             const Eigen::Ref<const Eigen::VectorXd>& lambda, Eigen::Ref<Eigen::VectorXd> grad_theta,
                             Eigen::Ref<Eigen::VectorXd> lambda_chi, Eigen::Ref<Eigen::VectorXd> lambda_u) const {
  Require(ModelCapability::kStacking, "StepVjp");
  CheckSize("StepVjp", "χ", chi.size(), state_dim_);
  CheckSize("StepVjp", "u", u.size(), shape_.nu);
  CheckSize("StepVjp", "λ", lambda.size(), state_dim_);
  CheckSize("StepVjp", "the θ gradient", grad_theta.size(), DoStacking().num_step_params);
  CheckSize("StepVjp", "(∂χ⁺/∂χ)ᵀλ", lambda_chi.size(), state_dim_);
  CheckSize("StepVjp", "(∂χ⁺/∂u)ᵀλ", lambda_u.size(), shape_.nu);
  DoStepVjp(chi, u, lambda, grad_theta, lambda_chi, lambda_u);
}

// NOLINTEND(performance-unnecessary-value-param)

// ---- Control ----------------------------------------------------------------------------------------

std::string RecurrentModel::class_name() const { return DoClassName(); }

std::unique_ptr<ModelHorizonKernel> RecurrentModel::MakeHorizonKernel(int max_stages) const {
  if (max_stages < 1) {
    throw std::invalid_argument("RecurrentModel::MakeHorizonKernel: max_stages must be >= 1, got " +
                                std::to_string(max_stages));
  }
  if (state_dim_ < 1) throw std::invalid_argument("RecurrentModel::MakeHorizonKernel: the model is empty");
  // A class's own kernel only when it claims one; else the generic kernel on StepJacobians.
  std::unique_ptr<ModelHorizonKernel> k = Has(ModelCapability::kHorizonKernel)
                                              ? DoMakeHorizonKernel(max_stages)
                                              : MakeGenericHorizonKernel(*this, max_stages);
  if (!k || k->state_dim() != state_dim_ || k->nu() != nu() || k->max_stages() < max_stages) {
    throw std::logic_error(
        "RecurrentModel::MakeHorizonKernel: the model class returned no kernel or one of other sizes");
  }
  return k;
}

TerminalWeight RecurrentModel::ControlTerminalWeight(const Eigen::MatrixXd& Q, double q) const {
  if (Q.rows() != state_dim_ || Q.cols() != state_dim_) {
    throw std::invalid_argument("RecurrentModel::ControlTerminalWeight: Q must be " + std::to_string(state_dim_) +
                                " × " + std::to_string(state_dim_));
  }
  if (!(q > 0) || !std::isfinite(q)) {
    throw std::invalid_argument("RecurrentModel::ControlTerminalWeight: q = λ_max(Q) must be finite and > 0");
  }
  if (!Has(ModelCapability::kTerminalWeight)) return {};  // none of its own: the MPC's default ingredient
  TerminalWeight w = DoControlTerminalWeight(Q, q);
  if (w.P_chi.size() != 0 && (w.P_chi.rows() != state_dim_ || w.P_chi.cols() != state_dim_ || !w.P_chi.allFinite())) {
    throw std::logic_error(
        "RecurrentModel::ControlTerminalWeight: the model class returned a P of the wrong size "
        "or with non-finite entries");
  }
  if (w.P_chi.size() != 0) w.q = q;
  return w;
}

std::string RecurrentModel::DoClassName() const { return ""; }

ModelDescription RecurrentModel::Description() const {
  ModelDescription d = DoDescription();
  const std::string cls = class_name();
  if (d.label.empty()) d.label = cls.empty() ? std::string("model") : cls + " model";
  if (d.state.empty()) d.state = "the model's state χ, state_dim = " + std::to_string(state_dim_);
  if (d.state_names.empty()) {
    for (int j = 0; j < state_dim_; ++j) d.state_names.push_back("chi" + std::to_string(j + 1));
  } else if (static_cast<int>(d.state_names.size()) != state_dim_) {
    throw std::logic_error("RecurrentModel::Description: the class '" + cls + "' names " +
                           std::to_string(d.state_names.size()) + " state entries, but state_dim is " +
                           std::to_string(state_dim_));
  }
  if (d.certificate_use.empty()) {
    d.certificate_use =
        "the MPC's terminal ingredient and the steady states (docs/models.md#terminal-ingredient) need a δISS model";
  }
  return d;
}

ModelDescription RecurrentModel::DoDescription() const { return {}; }

std::unique_ptr<ModelHorizonKernel> RecurrentModel::DoMakeHorizonKernel(int max_stages) const {
  return MakeGenericHorizonKernel(*this, max_stages);
}

TerminalWeight RecurrentModel::DoControlTerminalWeight(const Eigen::MatrixXd& /*Q*/, double /*q*/) const { return {}; }

}  // namespace issmpc
