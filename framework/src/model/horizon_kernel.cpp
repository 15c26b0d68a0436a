// The MPC horizon kernel of the model seam (model.h): ModelHorizonKernel's checked entries, and the
// generic kernel every class has by default (generic_horizon_kernel.h).
#include <algorithm>
#include <cstddef>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

#include "generic_horizon_kernel.h"
#include "issmpc/model.h"

namespace issmpc {
namespace {

/// The default horizon kernel: any class through Step and StepJacobians; no second-order part, so
/// the MPC of such a class is Gauss–Newton only. Each stage keeps the Jacobians it last evaluated
/// with the point (χ, u) they belong to: the MPC's gradient (Backward) and its residual Jacobian
/// (ForwardJacobians) at the same iterate then cost one StepJacobians per stage, not two, with the
/// same numbers (the point is compared by value; NaN never matches). Above kMaxCachedDoubles the cache
/// is off. Like the LSTM's kernel (which copies its weights), a kernel is for the model's θ when it
/// was made.
class GenericHorizonKernel final : public ModelHorizonKernel {
 public:
  GenericHorizonKernel(const RecurrentModel& model, int max_stages)
      : ModelHorizonKernel(model.state_dim(), model.nu(), max_stages),
        model_(model),
        d_(model.state_dim()),
        nu_(model.nu()),
        cached_(static_cast<double>(max_stages) * (d_ * d_ + d_ * nu_ + 2 * d_ + nu_) <= kMaxCachedDoubles),
        stages_(cached_ ? max_stages : 1),
        key_(Size(d_ + nu_)),
        next_(Size(d_)),
        a_(Size(d_ * d_)),
        b_(Size(d_ * nu_)),
        valid_(static_cast<std::size_t>(stages_), 0),
        adj_(d_) {}

 private:
  static constexpr double kMaxCachedDoubles = 4.0 * 1024 * 1024;  // 32 MB
  using ConstMap = Eigen::Map<const Eigen::VectorXd>;
  std::size_t Size(int per_stage) const {
    return static_cast<std::size_t>(stages_) * static_cast<std::size_t>(per_stage);
  }
  int Slot(int stage) const { return cached_ ? stage : 0; }
  double* Key(int slot) { return key_.data() + static_cast<std::ptrdiff_t>(slot) * (d_ + nu_); }
  double* Next(int slot) { return next_.data() + static_cast<std::ptrdiff_t>(slot) * d_; }
  double* A(int slot) { return a_.data() + static_cast<std::ptrdiff_t>(slot) * d_ * d_; }
  double* B(int slot) { return b_.data() + static_cast<std::ptrdiff_t>(slot) * d_ * nu_; }

  /// The stage's Jacobians at (χ, u) in its slot: evaluated unless the slot already holds that point
  /// (the Jacobians depend on the point only, so the one slot without the cache is reused the same way).
  int Jacobians(int stage, const double* chi, const double* u) {
    const int s = Slot(stage);
    double* key = Key(s);
    if (valid_[static_cast<std::size_t>(s)] != 0 && std::equal(chi, chi + d_, key) &&
        std::equal(u, u + nu_, key + d_)) {
      return s;
    }
    Eigen::Map<Eigen::MatrixXd> a(A(s), d_, d_), b(B(s), d_, nu_);
    model_.StepJacobians(ConstMap(chi, d_), ConstMap(u, nu_), Eigen::Map<Eigen::VectorXd>(Next(s), d_), a, b);
    std::copy(chi, chi + d_, key);
    std::copy(u, u + nu_, key + d_);
    valid_[static_cast<std::size_t>(s)] = 1;
    return s;
  }

  void DoForward(int /*stage*/, const double* chi, const double* u, double* chi_next) override {
    model_.Step(ConstMap(chi, d_), ConstMap(u, nu_), Eigen::Map<Eigen::VectorXd>(chi_next, d_));
  }
  void DoForwardJacobians(int stage, const double* chi, const double* u, double* chi_next, double* A_out,
                          double* B_out) override {
    const int s = Jacobians(stage, chi, u);
    std::copy(Next(s), Next(s) + d_, chi_next);
    std::copy(A(s), A(s) + static_cast<std::ptrdiff_t>(d_) * d_, A_out);
    std::copy(B(s), B(s) + static_cast<std::ptrdiff_t>(d_) * nu_, B_out);
  }
  void DoBackward(int stage, const double* chi, const double* u, const double* adj_next, double* adj_chi,
                  double* adj_u) override {
    const int s = Jacobians(stage, chi, u);
    const Eigen::Map<const Eigen::MatrixXd> a(A(s), d_, d_), b(B(s), d_, nu_);
    const ConstMap lam(adj_next, d_);
    Eigen::Map<Eigen::VectorXd>(adj_u, nu_).noalias() = b.transpose() * lam;
    adj_.noalias() = a.transpose() * lam;  // adj_chi may alias adj_next
    Eigen::Map<Eigen::VectorXd>(adj_chi, d_) = adj_;
  }

  const RecurrentModel& model_;
  const int d_, nu_;
  const bool cached_;
  const int stages_;
  std::vector<double> key_, next_, a_, b_;  // per slot: the point, χ⁺, A, B
  std::vector<char> valid_;
  Eigen::VectorXd adj_;
};

}  // namespace

std::unique_ptr<ModelHorizonKernel> MakeGenericHorizonKernel(const RecurrentModel& model, int max_stages) {
  return std::make_unique<GenericHorizonKernel>(model, max_stages);
}

ModelHorizonKernel::ModelHorizonKernel(int state_dim, int nu, int max_stages)
    : state_dim_(state_dim), nu_(nu), max_stages_(max_stages) {
  if (state_dim < 1 || nu < 1 || max_stages < 1) {
    throw std::invalid_argument("ModelHorizonKernel: state_dim, n_u and max_stages must be >= 1");
  }
}

void ModelHorizonKernel::CheckStage(const char* function, int stage) const {
  if (stage < 0 || stage >= max_stages_) {
    throw std::invalid_argument(std::string("ModelHorizonKernel::") + function + ": stage " + std::to_string(stage) +
                                " outside [0, " + std::to_string(max_stages_) + ")");
  }
}

void ModelHorizonKernel::Forward(int stage, const double* chi, const double* u, double* chi_next) {
  CheckStage("Forward", stage);
  DoForward(stage, chi, u, chi_next);
}

void ModelHorizonKernel::ForwardJacobians(int stage, const double* chi, const double* u, double* chi_next, double* A,
                                          double* B) {
  CheckStage("ForwardJacobians", stage);
  DoForwardJacobians(stage, chi, u, chi_next, A, B);
}

void ModelHorizonKernel::Backward(int stage, const double* chi, const double* u, const double* adj_next,
                                  double* adj_chi, double* adj_u) {
  CheckStage("Backward", stage);
  DoBackward(stage, chi, u, adj_next, adj_chi, adj_u);
}

void ModelHorizonKernel::TangentForward(int stage, const double* chi, const double* chi_dot, const double* u,
                                        const double* u_dot, double* chi_next, double* chi_next_dot) {
  CheckStage("TangentForward", stage);
  DoTangentForward(stage, chi, chi_dot, u, u_dot, chi_next, chi_next_dot);
}

void ModelHorizonKernel::TangentBackward(int stage, const double* adj_next, const double* adj_next_dot, double* adj_chi,
                                         double* adj_chi_dot, double* adj_u, double* adj_u_dot) {
  CheckStage("TangentBackward", stage);
  DoTangentBackward(stage, adj_next, adj_next_dot, adj_chi, adj_chi_dot, adj_u, adj_u_dot);
}

void ModelHorizonKernel::DoTangentForward(int /*stage*/, const double* /*chi*/, const double* /*chi_dot*/,
                                          const double* /*u*/, const double* /*u_dot*/, double* /*chi_next*/,
                                          double* /*chi_next_dot*/) {
  throw std::logic_error(
      "ModelHorizonKernel::TangentForward: this model class has no second-order kernel "
      "(has_second_order() is false: Gauss–Newton only)");
}

void ModelHorizonKernel::DoTangentBackward(int /*stage*/, const double* /*adj_next*/, const double* /*adj_next_dot*/,
                                           double* /*adj_chi*/, double* /*adj_chi_dot*/, double* /*adj_u*/,
                                           double* /*adj_u_dot*/) {
  throw std::logic_error(
      "ModelHorizonKernel::TangentBackward: this model class has no second-order kernel "
      "(has_second_order() is false: Gauss–Newton only)");
}

}  // namespace issmpc
