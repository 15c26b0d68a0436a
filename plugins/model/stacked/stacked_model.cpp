// StackedModel (stacked_model.h): a deep network of L ≥ 2 layers of one model class, built on the
// layers' model seam and its stacking hooks (model.h), docs/models.md#deep-networks. The sequence
// evaluator (BPTT and forward sensitivities through the layers) is in stacked_sequence.cpp.
#include "issmpc/stacked_model.h"

#include <cmath>
#include <stdexcept>
#include <utility>

#include <nlohmann/json.hpp>

#include "issmpc/error.h"
#include "issmpc/files.h"
#include "issmpc/rng.h"
#include "issmpc/model_weights.h"
#include "issmpc/work_buffer.h"

namespace issmpc {
namespace {
using nlohmann::json;

/// Scratch of StepJacobians on the stack up to this many doubles (beyond, one heap vector per call).
constexpr int kStackDoubles = 4096;

/// Layer l's seed: the stack's seed for the first, well-mixed others for the rest (layers of equal
/// sizes must not start equal).
std::uint64_t LayerSeed(std::uint64_t seed, std::size_t l) {
  return l == 0 ? seed : seed ^ (0x9E3779B97F4A7C15ULL * static_cast<std::uint64_t>(l));
}

std::string LayerName(std::size_t l) { return "layer" + std::to_string(l + 1); }

}  // namespace

StackedModel::StackedModel(std::string name, std::unique_ptr<RecurrentModel> layer_prototype, std::string layer_class)
    : name_(std::move(name)), layer_class_(std::move(layer_class)), prototype_(std::move(layer_prototype)) {
  if (!prototype_) throw std::invalid_argument("StackedModel: no layer prototype");
}

template <class SizeLayer>
void StackedModel::Build(const ModelShape& shape, const std::string& source, SizeLayer size_layer) {
  if (shape.layers.size() < 2) {
    throw InputError(source + ": the " + name_ + " model class stacks 2 to 8 layers of class " + layer_class_ +
                     ", got layers of " + std::to_string(shape.layers.size()) + " (one layer: class " + layer_class_ +
                     ")");
  }
  const std::string lacks = prototype_->Lacks(ModelCapability::kStacking, "a layer of the " + name_ + " stack");
  if (!lacks.empty()) throw InputError(source + ": " + lacks);
  std::vector<Layer> layers(shape.layers.size());
  int state = 0, params = 0;
  for (std::size_t l = 0; l < layers.size(); ++l) {
    Layer& layer = layers[l];
    layer.model = prototype_->Clone();
    layer.nu = l == 0 ? shape.nu : layers[l - 1].stacking.feed_size;
    ModelShape layer_shape;
    layer_shape.nu = layer.nu;
    layer_shape.ny = 1;  // unused: the stack has its own output map
    layer_shape.layers = {shape.layers[l]};
    size_layer(*layer.model, layer_shape, l);
    layer.stacking = layer.model->Stacking();
    layer.state_offset = state;
    layer.param_offset = params;
    state += layer.model->state_dim();
    params += layer.stacking.num_step_params;
  }
  layers_ = std::move(layers);
  num_layer_params_ = params;
  const int fed = layers_.back().stacking.feed_size;
  C_.setZero(shape.ny, fed);
  b_y_.setZero(shape.ny);
  SetSizes(shape, state, params + shape.ny * fed + shape.ny);
}

ModelCapabilities StackedModel::DoCapabilities() const {
  // Its sequence evaluator runs on the layers' stacking hooks; the rest is the layers' own.
  ModelCapabilities out{ModelCapability::kSequenceEvaluator};
  for (ModelCapability c :
       {ModelCapability::kCertificate, ModelCapability::kTrainingPenalty, ModelCapability::kInvariantBox}) {
    if (prototype_->Has(c)) out.Add(c);
  }
  return out;
}

void StackedModel::DoInitialize(const ModelShape& shape, std::uint64_t seed) {
  Build(shape, "model shape", [seed](RecurrentModel& layer, const ModelShape& s, std::size_t l) {
    layer.Initialize(s, LayerSeed(seed, l));
    // The layer's own output map is not used in a stack: zeros, so that files show none.
    Eigen::VectorXd theta(layer.num_params());
    layer.GetParams(theta);
    const int step = layer.Stacking().num_step_params;
    theta.tail(layer.num_params() - step).setZero();
    layer.SetParams(theta);
  });
  Rng rng(seed, 0x57AC);  // C as the layers' own output maps are drawn: uniform in ±1/√(fed size)
  const double s = 1.0 / std::sqrt(static_cast<double>(C_.cols()));
  for (Eigen::Index c = 0; c < C_.cols(); ++c)
    for (Eigen::Index r = 0; r < C_.rows(); ++r) C_(r, c) = rng.Uniform(-s, s);
}

void StackedModel::DoLoadWeights(const ModelShape& shape, const std::string& weights_json, const std::string& source) {
  const WeightsReader w(weights_json, source);
  const std::vector<std::string> layers = w.Objects("layers", static_cast<int>(shape.layers.size()));
  Build(shape, source, [&](RecurrentModel& layer, const ModelShape& s, std::size_t l) {
    layer.LoadWeights(s, layers[l], source + " (weights.layers[" + std::to_string(l) + "])");
  });
  C_ = w.Matrix("C", shape.ny, static_cast<int>(C_.cols()));
  b_y_ = w.Vector("b_y", shape.ny);
}

std::string StackedModel::DoWeightsJson() const {
  WeightsWriter w;
  std::vector<std::string> layers;
  for (const Layer& l : layers_) layers.push_back(l.model->WeightsJson());
  w.Objects("layers", layers);
  w.Matrix("C", C_);
  w.Vector("b_y", b_y_);
  return w.Json();
}

void StackedModel::DoGetParams(double* theta) const {
  for (const Layer& l : layers_) {
    Eigen::VectorXd own(l.model->num_params());
    l.model->GetParams(own);
    Eigen::Map<Eigen::VectorXd>(theta + l.param_offset, l.stacking.num_step_params) =
        own.head(l.stacking.num_step_params);
  }
  Eigen::Map<Eigen::MatrixXd>(theta + num_layer_params_, C_.rows(), C_.cols()) = C_;
  Eigen::Map<Eigen::VectorXd>(theta + num_layer_params_ + C_.size(), b_y_.size()) = b_y_;
}

void StackedModel::DoSetParams(const double* theta) {
  for (Layer& l : layers_) {
    Eigen::VectorXd own(l.model->num_params());
    l.model->GetParams(own);  // keeps the layer's unused output map
    own.head(l.stacking.num_step_params) =
        Eigen::Map<const Eigen::VectorXd>(theta + l.param_offset, l.stacking.num_step_params);
    l.model->SetParams(own);
  }
  C_ = Eigen::Map<const Eigen::MatrixXd>(theta + num_layer_params_, C_.rows(), C_.cols());
  b_y_ = Eigen::Map<const Eigen::VectorXd>(theta + num_layer_params_ + C_.size(), b_y_.size());
}

std::unique_ptr<RecurrentModel> StackedModel::DoClone() const {
  auto copy = std::make_unique<StackedModel>(name_, prototype_->Clone(), layer_class_);
  for (const Layer& l : layers_) {
    Layer c;
    c.model = l.model->Clone();
    c.nu = l.nu;
    c.state_offset = l.state_offset;
    c.param_offset = l.param_offset;
    c.stacking = l.stacking;
    copy->layers_.push_back(std::move(c));
  }
  copy->num_layer_params_ = num_layer_params_;
  copy->C_ = C_;
  copy->b_y_ = b_y_;
  copy->SetSizes(shape(), state_dim(), num_params());
  return copy;
}

// NOLINTBEGIN(performance-unnecessary-value-param): an Eigen::Ref is a view, passed on by value as
// Eigen documents it (the class writes through it).
void StackedModel::DoStep(const Eigen::Ref<const Eigen::VectorXd>& chi, const Eigen::Ref<const Eigen::VectorXd>& u,
                          Eigen::Ref<Eigen::VectorXd> chi_next) const {
  // Layer by layer, bottom up: layer l reads its own χ^l (which chi_next may alias: each layer allows
  // that) and the fed part of layer l − 1's χ⁺, written just before.
  for (std::size_t l = 0; l < layers_.size(); ++l) {
    const Layer& layer = layers_[l];
    const int o = layer.state_offset, d = layer.model->state_dim();
    layer.model->Step(chi.segment(o, d), Input(l, u.data(), chi_next.data()), chi_next.segment(o, d));
  }
}

void StackedModel::DoStepJacobians(const Eigen::Ref<const Eigen::VectorXd>& chi,
                                   const Eigen::Ref<const Eigen::VectorXd>& u, Eigen::Ref<Eigen::VectorXd> chi_next,
                                   Eigen::Ref<Eigen::MatrixXd> d_chi, Eigen::Ref<Eigen::MatrixXd> d_u) const {
  // Chain rule: with A^l, B^l layer l's own Jacobians and F^{l−1} the fed rows of the layer below,
  //   ∂χ^l⁺/∂χ = A^l on its own block + B^l F^{l−1} ∂χ^{l−1}⁺/∂χ,   ∂χ^l⁺/∂u = B^l F^{l−1} ∂χ^{l−1}⁺/∂u.
  d_chi.setZero();
  d_u.setZero();
  Eigen::Index scratch = 0;
  for (const Layer& l : layers_) scratch = std::max<Eigen::Index>(scratch, Eigen::Index{l.model->state_dim()} * l.nu);
  WorkBuffer<kStackDoubles> buf(scratch);
  for (std::size_t l = 0; l < layers_.size(); ++l) {
    const Layer& layer = layers_[l];
    const int o = layer.state_offset, d = layer.model->state_dim();
    if (l == 0) {
      layer.model->StepJacobians(chi.segment(o, d), u, chi_next.segment(o, d), d_chi.block(o, o, d, d),
                                 d_u.middleRows(o, d));
      continue;
    }
    Eigen::Map<Eigen::MatrixXd> b(buf.data(), d, layer.nu);
    layer.model->StepJacobians(chi.segment(o, d), Input(l, u.data(), chi_next.data()), chi_next.segment(o, d),
                               d_chi.block(o, o, d, d), b);
    const int fed = fed_offset(layers_[l - 1]);
    d_chi.block(o, 0, d, o).noalias() = b * d_chi.block(fed, 0, layer.nu, o);
    d_u.middleRows(o, d).noalias() = b * d_u.middleRows(fed, layer.nu);
  }
}

void StackedModel::DoOutput(const Eigen::Ref<const Eigen::VectorXd>& chi, Eigen::Ref<Eigen::VectorXd> y) const {
  y.noalias() = C_ * chi.segment(fed_offset(layers_.back()), C_.cols());
  y += b_y_;
}

// NOLINTEND(performance-unnecessary-value-param)

void StackedModel::DoOutputMap(Eigen::MatrixXd* c_chi, Eigen::VectorXd* b_y) const {
  c_chi->setZero(C_.rows(), state_dim());
  c_chi->middleCols(fed_offset(layers_.back()), C_.cols()) = C_;
  *b_y = b_y_;
}

ModelCertificate StackedModel::DoCertify(double u_max) const {
  ModelCertificate out;
  out.u_max = u_max;
  out.iss = true;
  out.delta_iss = true;
  json figures;
  figures["u_max"] = u_max;
  figures["layer_class"] = layer_class_;
  figures["layers"] = json::array();
  std::vector<double> residuals;
  for (std::size_t l = 0; l < layers_.size(); ++l) {
    const double layer_u_max = l == 0 ? u_max : 1.0;  // a layer above the first is fed a state in [−1, 1]
    const ModelCertificate c = layers_[l].model->Certify(layer_u_max);
    out.iss = out.iss && c.iss;
    out.delta_iss = out.delta_iss && c.delta_iss;
    json layer = json::parse(c.json);
    layer["iss"] = c.iss;
    layer["delta_iss"] = c.delta_iss;
    for (std::size_t r = 0; r < c.residual_names.size(); ++r) {
      out.residual_names.push_back(LayerName(l) + "." + c.residual_names[r]);
      residuals.push_back(c.residuals[static_cast<Eigen::Index>(r)]);
    }
    figures["layers"].push_back(std::move(layer));
  }
  out.residuals = Eigen::Map<const Eigen::VectorXd>(residuals.data(), static_cast<Eigen::Index>(residuals.size()));
  figures["iss"] = out.iss;
  figures["delta_iss"] = out.delta_iss;
  out.json = figures.dump();
  return out;
}

void StackedModel::DoStabilityResiduals(double u_max, double smoothing, Eigen::VectorXd* residuals,
                                        Eigen::MatrixXd* gradients) const {
  std::vector<Eigen::VectorXd> r(layers_.size());
  std::vector<Eigen::MatrixXd> g(layers_.size());
  Eigen::Index total = 0;
  for (std::size_t l = 0; l < layers_.size(); ++l) {
    layers_[l].model->StabilityResiduals(l == 0 ? u_max : 1.0, smoothing, &r[l], gradients ? &g[l] : nullptr);
    total += r[l].size();
  }
  residuals->resize(total);
  if (gradients) gradients->setZero(num_params(), total);
  Eigen::Index at = 0;
  for (std::size_t l = 0; l < layers_.size(); ++l) {
    residuals->segment(at, r[l].size()) = r[l];
    if (gradients) {
      const int p = layers_[l].stacking.num_step_params;  // the layer's output map is not in θ
      gradients->block(layers_[l].param_offset, at, p, r[l].size()) = g[l].topRows(p);
    }
    at += r[l].size();
  }
}

Eigen::VectorXd StackedModel::DoStateBound(double u_max) const {
  Eigen::VectorXd bound(state_dim());
  for (std::size_t l = 0; l < layers_.size(); ++l) {
    const Layer& layer = layers_[l];
    bound.segment(layer.state_offset, layer.model->state_dim()) = layer.model->StateBound(l == 0 ? u_max : 1.0);
  }
  return bound;
}

void AddStackedModelPlugin(Registrar& registrar, PluginDescriptor descriptor, const std::string& layer_class) {
  descriptor.category = PluginCategory::kModel;
  const PluginRegistry* registry = &registrar.registry();  // the registry outlives its factories (plugin.h)
  std::string name = descriptor.name;
  registrar.AddFactory(
      std::move(descriptor),
      [registry, name, layer_class](const Options& /*options*/) -> std::unique_ptr<PluginObject> {
        if (!registry->Has(PluginCategory::kModel, layer_class)) {
          throw InputError("the model class " + name + " stacks layers of the model plugin '" + layer_class +
                           "': " + registry->UnknownPluginMessage(PluginCategory::kModel, layer_class));
        }
        return std::make_unique<StackedModel>(name, registry->CreateWithDefaults<RecurrentModel>(layer_class),
                                              layer_class);
      });
}

}  // namespace issmpc
