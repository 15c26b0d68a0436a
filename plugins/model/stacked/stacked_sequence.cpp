// The sequence evaluator of a StackedModel (stacked_model.h): the free-run MSE with its gradient by
// back-propagation through time through the layers, and the residuals with their Jacobian in θ by
// forward sensitivities, both built on the layers' stacking hooks (model.h). Every work array is
// sized when the evaluator is made (and the trajectory once per longer experiment), so the per-step
// loops do not allocate.
#include <algorithm>
#include <vector>

#include "issmpc/stacked_model.h"

namespace issmpc {

class StackedSequence final : public ModelSequenceEvaluator {
 public:
  explicit StackedSequence(const StackedModel& model);

 private:
  using Layer = StackedModel::Layer;
  double DoMse(const Eigen::MatrixXd& u, const Eigen::MatrixXd& y_target, int washout, const Eigen::VectorXd& chi0,
               Eigen::VectorXd* gradient) override;
  void DoResiduals(const Eigen::MatrixXd& u, const Eigen::MatrixXd& y_target, int washout, const Eigen::VectorXd& chi0,
                   double* residuals, double* jacobian_row_major) override;
  /// χ(k) for k < T into chi_.
  void Forward(const Eigen::MatrixXd& u, const Eigen::VectorXd& chi0);
  /// e = y(k) − y_target(k) into e_, for the state χ(k).
  void OutputError(const Eigen::Ref<const Eigen::VectorXd>& chi, const Eigen::MatrixXd& y_target, int k);
  /// Transition k backwards: lambda_ holds ∂L/∂χ(k+1) and becomes ∂L/∂χ(k) through that transition;
  /// adds the layers' (∂χ(k+1)/∂θ^l)ᵀ λ to the gradient.
  void Backward(const Eigen::MatrixXd& u, int k, Eigen::VectorXd* gradient);
  /// Transition k forwards with the sensitivities: next_ = F(cur_, u(k)), s_ ← ∂χ(k+1)/∂θ.
  void PropagateSensitivities();

  const StackedModel& m_;
  int fed_ = 0, fed_size_ = 0;  // where C reads χ
  Eigen::MatrixXd chi_;         // χ(k), one column per step
  Eigen::VectorXd uk_, lambda_, mu_, lambda_u_, e_, unit_, cur_, next_;
  Eigen::MatrixXd s_;                   // ∂χ/∂θ^{1..L} (state_dim × Σ num_step_params)
  Eigen::MatrixXd s_new_;               // one layer's rows of ∂χ⁺/∂θ
  Eigen::MatrixXd p_t_;                 // (∂χ^l⁺/∂θ^l)ᵀ of one layer, by its unit vector–Jacobian products
  std::vector<Eigen::MatrixXd> a_, b_;  // each layer's ∂χ^l⁺/∂χ^l and ∂χ^l⁺/∂(its input)
};

StackedSequence::StackedSequence(const StackedModel& model) : m_(model) {
  const int D = m_.state_dim();
  int max_d = 0, max_nu = 0, max_p = 0;
  for (const Layer& l : m_.layers_) {
    max_d = std::max(max_d, l.model->state_dim());
    max_nu = std::max(max_nu, l.nu);
    max_p = std::max(max_p, l.stacking.num_step_params);
    a_.emplace_back(l.model->state_dim(), l.model->state_dim());
    b_.emplace_back(l.model->state_dim(), l.nu);
  }
  fed_ = m_.fed_offset(m_.layers_.back());
  fed_size_ = static_cast<int>(m_.C_.cols());
  uk_.resize(m_.nu());
  lambda_.resize(D);
  mu_.resize(D);
  lambda_u_.resize(max_nu);
  e_.resize(m_.ny());
  unit_.resize(max_d);
  cur_.resize(D);
  next_.resize(D);
  s_.resize(D, m_.num_layer_params_);
  s_new_.resize(max_d, m_.num_layer_params_);
  p_t_.resize(max_p, max_d);
}

void StackedSequence::Forward(const Eigen::MatrixXd& u, const Eigen::VectorXd& chi0) {
  const Eigen::Index T = u.rows();
  if (chi_.rows() != m_.state_dim() || chi_.cols() < T) chi_.resize(m_.state_dim(), T);
  chi_.col(0) = chi0;
  for (Eigen::Index k = 0; k + 1 < T; ++k) {
    uk_ = u.row(k).transpose();
    m_.Step(chi_.col(k), uk_, chi_.col(k + 1));
  }
}

void StackedSequence::OutputError(const Eigen::Ref<const Eigen::VectorXd>& chi, const Eigen::MatrixXd& y_target,
                                  int k) {
  e_.noalias() = m_.C_ * chi.segment(fed_, fed_size_);
  e_ += m_.b_y_ - y_target.row(k).transpose();
}

double StackedSequence::DoMse(const Eigen::MatrixXd& u, const Eigen::MatrixXd& y_target, int washout,
                              const Eigen::VectorXd& chi0, Eigen::VectorXd* gradient) {
  const int T = static_cast<int>(u.rows()), ny = m_.ny();
  Forward(u, chi0);
  const double c = 1.0 / (static_cast<double>(ny) * (T - washout));
  double loss = 0.0;
  for (int k = washout; k < T; ++k) {
    OutputError(chi_.col(k), y_target, k);
    loss += e_.squaredNorm();
  }
  loss *= c;
  if (gradient == nullptr) return loss;
  const int pl = m_.num_layer_params_;
  Eigen::Map<Eigen::MatrixXd> g_c(gradient->data() + pl, ny, fed_size_);
  Eigen::Map<Eigen::VectorXd> g_b(gradient->data() + pl + ny * fed_size_, ny);
  lambda_.setZero();
  for (int k = T - 1; k >= 0; --k) {
    if (k + 1 < T) Backward(u, k, gradient);
    if (k >= washout) {
      OutputError(chi_.col(k), y_target, k);
      e_ *= 2.0 * c;
      g_c.noalias() += e_ * chi_.col(k).segment(fed_, fed_size_).transpose();
      g_b += e_;
      lambda_.segment(fed_, fed_size_).noalias() += m_.C_.transpose() * e_;
    }
  }
  return loss;
}

void StackedSequence::Backward(const Eigen::MatrixXd& u, int k, Eigen::VectorXd* gradient) {
  // Top layer first: layer l's input adjoint (∂χ^l⁺/∂v)ᵀ μ^l adds to the adjoint of the fed part of
  // layer l − 1's χ⁺, which that layer then propagates.
  uk_ = u.row(k).transpose();
  mu_ = lambda_;
  for (std::size_t l = m_.layers_.size(); l-- > 0;) {
    const Layer& layer = m_.layers_[l];
    const int o = layer.state_offset, d = layer.model->state_dim();
    layer.model->StepVjp(chi_.col(k).segment(o, d), m_.Input(l, uk_.data(), chi_.col(k + 1).data()), mu_.segment(o, d),
                         gradient->segment(layer.param_offset, layer.stacking.num_step_params), lambda_.segment(o, d),
                         lambda_u_.head(layer.nu));
    if (l > 0) mu_.segment(m_.fed_offset(m_.layers_[l - 1]), layer.nu) += lambda_u_.head(layer.nu);
  }
}

void StackedSequence::DoResiduals(const Eigen::MatrixXd& u, const Eigen::MatrixXd& y_target, int washout,
                                  const Eigen::VectorXd& chi0, double* residuals, double* jacobian_row_major) {
  const int T = static_cast<int>(u.rows()), ny = m_.ny(), P = m_.num_params(), pl = m_.num_layer_params_;
  cur_ = chi0;
  if (jacobian_row_major != nullptr) s_.setZero();
  int row = 0;
  for (int k = 0; k < T; ++k) {
    if (k >= washout) {
      OutputError(cur_, y_target, k);
      for (int r = 0; r < ny; ++r, ++row) {
        residuals[row] = e_[r];
        if (jacobian_row_major == nullptr) continue;
        // e_r = C_r F χ^L + b_r: ∂/∂θ^{1..L} = C_r F S, ∂/∂C_{r,j} = (F χ^L)_j, ∂/∂b_r = 1.
        Eigen::Map<Eigen::RowVectorXd> J(jacobian_row_major + static_cast<std::ptrdiff_t>(row) * P, P);
        J.head(pl).noalias() = m_.C_.row(r) * s_.middleRows(fed_, fed_size_);
        J.tail(P - pl).setZero();
        for (int j = 0; j < fed_size_; ++j) J[pl + j * ny + r] = cur_[fed_ + j];
        J[pl + ny * fed_size_ + r] = 1.0;
      }
    }
    if (k + 1 == T) break;
    uk_ = u.row(k).transpose();
    if (jacobian_row_major != nullptr) {
      PropagateSensitivities();
    } else {
      m_.Step(cur_, uk_, next_);
    }
    cur_.swap(next_);
  }
}

void StackedSequence::PropagateSensitivities() {
  // S^l⁺ = A^l S^l + B^l F^{l−1} S^{l−1}⁺ + [∂χ^l⁺/∂θ^l in θ^l's columns], bottom up (the layer below
  // is already at k + 1). Layer l depends on θ^1 … θ^l only: the columns after θ^l stay zero.
  for (std::size_t l = 0; l < m_.layers_.size(); ++l) {
    const Layer& layer = m_.layers_[l];
    const int o = layer.state_offset, d = layer.model->state_dim();
    const int po = layer.param_offset, p = layer.stacking.num_step_params, cols = po + p;
    const Eigen::Map<const Eigen::VectorXd> v = m_.Input(l, uk_.data(), next_.data());
    layer.model->StepJacobians(cur_.segment(o, d), v, next_.segment(o, d), a_[l], b_[l]);
    for (int i = 0; i < d; ++i) {  // row i of ∂χ^l⁺/∂θ^l = (∂χ^l⁺/∂θ^l)ᵀ e_i
      unit_.head(d).setZero();
      unit_[i] = 1.0;
      p_t_.col(i).head(p).setZero();
      layer.model->StepVjp(cur_.segment(o, d), v, unit_.head(d), p_t_.col(i).head(p), lambda_.head(d),
                           lambda_u_.head(layer.nu));
    }
    auto s_next = s_new_.topLeftCorner(d, cols);
    s_next.noalias() = a_[l] * s_.block(o, 0, d, cols);
    if (l > 0) s_next.noalias() += b_[l] * s_.block(m_.fed_offset(m_.layers_[l - 1]), 0, layer.nu, cols);
    s_next.middleCols(po, p) += p_t_.topLeftCorner(p, d).transpose();
    s_.block(o, 0, d, cols) = s_next;
  }
}

std::unique_ptr<ModelSequenceEvaluator> StackedModel::DoMakeSequenceEvaluator() const {
  return std::make_unique<StackedSequence>(*this);
}

}  // namespace issmpc
