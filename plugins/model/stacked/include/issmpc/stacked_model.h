#pragma once
// A deep (stacked) network (docs/models.md#deep-networks): L ≥ 2 layers of one model class, each a
// single-layer model behind the model seam (issmpc/model.h) that provides the stacking hooks
// (RecurrentModel::Stacking, StepVjp). Layer 1 gets u(k); layer ℓ > 1 gets the part of layer ℓ − 1's
// next state that the class feeds on (an LSTM's ξ⁺, a GRU's x⁺), so the stack is one system
//
//   χ = [χ¹; …; χ^L],   χ¹⁺ = f¹(χ¹, u),   χ^ℓ⁺ = f^ℓ(χ^ℓ, F^{ℓ−1} χ^{ℓ−1}⁺),   y = C F^L χ^L + b_y
//
// with F^ℓ the selection of layer ℓ's fed part. θ = [θ¹; …; θ^L; vec(C); b_y], θ^ℓ the leading
// num_step_params entries of layer ℓ's own θ (what its step depends on; a layer's own output map is
// not used and stays out of θ), vec column-major. The certificate is per layer: layer 1 for the
// caller's u_max, every other layer for u_max = 1 (its input is a state in [−1, 1]); the stack is
// (δ)ISS when every layer is; the residuals are named "layer<ℓ>.<name>" in layer order.
//
// Model file weights: {"layers": [layer 1's weights, …, layer L's] (each the layer class's own
// "weights" object for n_u = the fed size of the layer below, n_y = 1, its output map unused and
// written as zeros), "C": n_y rows of the last layer's fed size, "b_y": n_y numbers}.
#include <memory>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "issmpc/model.h"
#include "issmpc/plugin.h"

namespace issmpc {

class StackedSequence;

class StackedModel final : public RecurrentModel {
 public:
  /// `name`: the stack's model class (messages); `layer_prototype`: an unsized model of the layer
  /// class, whose Clone() makes each layer; `layer_class`: that class's plugin name. Throws
  /// std::invalid_argument for a null prototype.
  StackedModel(std::string name, std::unique_ptr<RecurrentModel> layer_prototype, std::string layer_class);

  int num_layers() const { return static_cast<int>(layers_.size()); }
  /// Layer l (0-based) as a single-layer model; its state is χ[state_offset(l), + its state_dim()).
  const RecurrentModel& layer(int l) const { return *layers_.at(static_cast<std::size_t>(l)).model; }
  int state_offset(int l) const { return layers_.at(static_cast<std::size_t>(l)).state_offset; }
  /// Where θ^l starts in the stack's θ.
  int param_offset(int l) const { return layers_.at(static_cast<std::size_t>(l)).param_offset; }
  const std::string& layer_class() const { return layer_class_; }

 private:
  friend class StackedSequence;
  struct Layer {
    std::unique_ptr<RecurrentModel> model;
    int nu = 0;            // its input size: n_u, or the fed size of the layer below
    int state_offset = 0;  // in χ
    int param_offset = 0;  // in θ
    RecurrentModel::StackingInfo stacking;
  };
  /// The sizes and feeds of the layers after each has been sized by `size_layer(layer, shape, l)`.
  template <class SizeLayer>
  void Build(const ModelShape& shape, const std::string& source, SizeLayer size_layer);
  int fed_offset(const Layer& l) const { return l.state_offset + l.stacking.feed_offset; }
  /// Layer l's input: u (n_u numbers at `u`) for the first layer, else the fed part of layer l − 1's
  /// next state in the stack's χ⁺ (at `chi_next`).
  Eigen::Map<const Eigen::VectorXd> Input(std::size_t l, const double* u, const double* chi_next) const {
    if (l == 0) return {u, layers_[0].nu};
    return {chi_next + fed_offset(layers_[l - 1]), layers_[l].nu};
  }

  void DoInitialize(const ModelShape& shape, std::uint64_t seed) override;
  std::string DoClassName() const override { return name_; }  // the stack's plugin name (observers ask)
  /// A stack offers what every layer does of the certificate, the penalty, the sequence evaluator
  /// and the invariant box (its layers are one class, so the prototype's say); it is no layer itself.
  ModelCapabilities DoCapabilities() const override;
  void DoLoadWeights(const ModelShape& shape, const std::string& weights_json, const std::string& source) override;
  std::string DoWeightsJson() const override;
  void DoGetParams(double* theta) const override;
  void DoSetParams(const double* theta) override;
  std::unique_ptr<RecurrentModel> DoClone() const override;
  void DoStep(const Eigen::Ref<const Eigen::VectorXd>& chi, const Eigen::Ref<const Eigen::VectorXd>& u,
              Eigen::Ref<Eigen::VectorXd> chi_next) const override;
  void DoStepJacobians(const Eigen::Ref<const Eigen::VectorXd>& chi, const Eigen::Ref<const Eigen::VectorXd>& u,
                       Eigen::Ref<Eigen::VectorXd> chi_next, Eigen::Ref<Eigen::MatrixXd> d_chi,
                       Eigen::Ref<Eigen::MatrixXd> d_u) const override;
  void DoOutput(const Eigen::Ref<const Eigen::VectorXd>& chi, Eigen::Ref<Eigen::VectorXd> y) const override;
  void DoOutputMap(Eigen::MatrixXd* c_chi, Eigen::VectorXd* b_y) const override;
  std::unique_ptr<ModelSequenceEvaluator> DoMakeSequenceEvaluator() const override;
  ModelCertificate DoCertify(double u_max) const override;
  void DoStabilityResiduals(double u_max, double smoothing, Eigen::VectorXd* residuals,
                            Eigen::MatrixXd* gradients) const override;
  Eigen::VectorXd DoStateBound(double u_max) const override;

  std::string name_, layer_class_;
  std::unique_ptr<RecurrentModel> prototype_;
  std::vector<Layer> layers_;
  int num_layer_params_ = 0;  // Σ_ℓ num_step_params of the layers: where C starts in θ
  Eigen::MatrixXd C_;         // n_y × the last layer's fed size
  Eigen::VectorXd b_y_;
};

/// Registers, into the module's `registrar`, a model plugin `descriptor.name` whose models are stacks
/// of layers of the model plugin `layer_class`; each stack gets its layer prototype from the registry
/// when it is created (the layer class's module may load after this one). Creating it when no
/// plugin `layer_class` is loaded is an InputError with the registry's "unknown plugin" message.
void AddStackedModelPlugin(Registrar& registrar, PluginDescriptor descriptor, const std::string& layer_class);

}  // namespace issmpc
