// The capabilities of the model seam (model.h): what a class may offer beyond the core, how a stage
// asks (Has, Lacks), and the entries' refusal when a class lacks one (Require). The defaults of the
// capabilities' Do… hooks are never reached: the public entry refuses first.
#include <stdexcept>
#include <string>

#include "issmpc/model.h"

namespace issmpc {

const char* ToString(ModelCapability capability) {
  switch (capability) {
    case ModelCapability::kCertificate:
      return "certificate";
    case ModelCapability::kTrainingPenalty:
      return "training_penalty";
    case ModelCapability::kSequenceEvaluator:
      return "sequence_evaluator";
    case ModelCapability::kInvariantBox:
      return "invariant_box";
    case ModelCapability::kStacking:
      return "stacking";
    case ModelCapability::kHorizonKernel:
      return "horizon_kernel";
    case ModelCapability::kTerminalWeight:
      return "terminal_weight";
  }
  return "?";
}

const char* Describe(ModelCapability capability) {
  switch (capability) {
    case ModelCapability::kCertificate:
      return "the ISS/δISS certificate read off the weights";
    case ModelCapability::kTrainingPenalty:
      return "the certificate's residuals with their gradients in θ, the training penalty";
    case ModelCapability::kSequenceEvaluator:
      return "the free-run loss with its gradient and residual Jacobian in θ, for trainers";
    case ModelCapability::kInvariantBox:
      return "a box holding the invariant set, where random initial states are drawn";
    case ModelCapability::kStacking:
      return "the stacking hooks, to be a layer of a deep network";
    case ModelCapability::kHorizonKernel:
      return "an MPC horizon kernel of its own";
    case ModelCapability::kTerminalWeight:
      return "an MPC terminal weight of its own";
  }
  return "?";
}

ModelCapabilities::ModelCapabilities(std::initializer_list<ModelCapability> capabilities) {
  for (ModelCapability c : capabilities) Add(c);
}

ModelCapabilities& ModelCapabilities::Add(ModelCapability c) {
  bits_ |= static_cast<unsigned>(c);
  return *this;
}

std::vector<ModelCapability> ModelCapabilities::All() {
  return {ModelCapability::kCertificate,   ModelCapability::kTrainingPenalty, ModelCapability::kSequenceEvaluator,
          ModelCapability::kInvariantBox,  ModelCapability::kStacking,        ModelCapability::kHorizonKernel,
          ModelCapability::kTerminalWeight};
}

std::vector<ModelCapability> ModelCapabilities::List() const {
  std::vector<ModelCapability> out;
  for (ModelCapability c : All()) {
    if (Has(c)) out.push_back(c);
  }
  return out;
}

ModelCapabilities RecurrentModel::capabilities() const { return DoCapabilities(); }

std::string RecurrentModel::Lacks(ModelCapability c, const std::string& needed_for) const {
  const ModelCapabilities offered = capabilities();
  if (offered.Has(c)) return "";
  std::string list;
  for (ModelCapability o : offered.List()) list += (list.empty() ? "" : ", ") + std::string(ToString(o));
  const std::string cls = class_name().empty() ? std::string("of this model") : "'" + class_name() + "'";
  return "the model class " + cls + " does not offer the capability '" + ToString(c) + "' (" + Describe(c) +
         "), which " + needed_for + " needs; it offers: " + (list.empty() ? std::string("the core only") : list);
}

void RecurrentModel::Require(ModelCapability c, const char* entry) const {
  if (Has(c)) return;  // no message is built on the way through (StepVjp runs per step of a stack)
  throw std::logic_error(Lacks(c, std::string("RecurrentModel::") + entry) + " (a stage checks Lacks at validation)");
}

std::unique_ptr<ModelSequenceEvaluator> RecurrentModel::DoMakeSequenceEvaluator() const {
  throw std::logic_error("RecurrentModel::DoMakeSequenceEvaluator: not overridden by a class that claims it");
}

ModelCertificate RecurrentModel::DoCertify(double /*u_max*/) const {
  throw std::logic_error("RecurrentModel::DoCertify: not overridden by a class that claims it");
}

void RecurrentModel::DoStabilityResiduals(double /*u_max*/, double /*smoothing*/, Eigen::VectorXd* /*residuals*/,
                                          Eigen::MatrixXd* /*gradients*/) const {
  throw std::logic_error("RecurrentModel::DoStabilityResiduals: not overridden by a class that claims it");
}

Eigen::VectorXd RecurrentModel::DoStateBound(double /*u_max*/) const {
  throw std::logic_error("RecurrentModel::DoStateBound: not overridden by a class that claims it");
}

RecurrentModel::StackingInfo RecurrentModel::DoStacking() const { return {}; }

// NOLINTBEGIN(performance-unnecessary-value-param): Eigen::Ref views
void RecurrentModel::DoStepVjp(const Eigen::Ref<const Eigen::VectorXd>& /*chi*/,
                               const Eigen::Ref<const Eigen::VectorXd>& /*u*/,
                               const Eigen::Ref<const Eigen::VectorXd>& /*lambda*/,
                               Eigen::Ref<Eigen::VectorXd> /*grad_theta*/, Eigen::Ref<Eigen::VectorXd> /*lambda_chi*/,
                               Eigen::Ref<Eigen::VectorXd> /*lambda_u*/) const {
  throw std::logic_error("RecurrentModel::DoStepVjp: not overridden by a class that claims stacking");
}
// NOLINTEND(performance-unnecessary-value-param)

}  // namespace issmpc
