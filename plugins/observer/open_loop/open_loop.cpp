// observer/open_loop: the paper's observer eq. (obsv:model) with L_f = L_i = L_o = 0, i.e. the model
// simulated alongside the plant, χ̂⁺ = f(χ̂, u). The measurement is not used. For a δISS model
// (ρ(A_δ) < 1, Thm 2) the estimation error still vanishes, at the model's own contraction rate: this
// is the baseline the tuned observer of Prop. 3 is compared with (Section "Observer design": "L = 0
// ... corresponding to an open-loop state observer ... Â = A_δ").
#include <Eigen/LU>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <string>
#include <utility>

#include "issmpc/certificate.h"
#include "issmpc/model_lstm.h"
#include "issmpc/observer.h"
#include "issmpc/plugin.h"
#include "issmpc/text.h"

namespace {

using issmpc::Num;
using issmpc::ObserverResult;

/// ‖M‖₂ of a 2 × 2 matrix (largest singular value, closed form).
double Norm2x2(const Eigen::Matrix2d& m) {
  const double f = m.squaredNorm(), d = m.determinant();
  return std::sqrt(0.5 * (f + std::sqrt(std::max(0.0, f * f - 4.0 * d * d))));
}

class OpenLoopObserver final : public issmpc::Observer {
 public:
  explicit OpenLoopObserver(const issmpc::Options& /*options*/) {}

 private:
  ObserverResult DoInitialize(const issmpc::RecurrentModel& seam_model, issmpc::ObserverDesign* design) override {
    if (!issmpc::IsLstm(seam_model)) return DesignAnyClass(seam_model, design);
    const issmpc::LstmModel model = issmpc::LstmModelOf(seam_model);  // the LSTM's own figures (Thm 2)
    const issmpc::LstmCertificate c = issmpc::Certify(model);
    design->gain = Eigen::MatrixXd::Zero(3 * model.nx(), model.ny());
    design->values = {
        {"rho_A_delta", c.rho_A_delta}, {"norm_A_delta", Norm2x2(c.A_delta)}, {"delta_iss", c.delta_iss ? 1.0 : 0.0}};
    design->description = "open loop (L = 0): the model simulated alongside the plant; " +
                          (c.delta_iss ? "the error contracts as in Thm 2, rho(A_delta) = " + Num(c.rho_A_delta, 4)
                                       : std::string("the model is NOT certified delta-ISS (r1 = ") + Num(c.r1, 4) +
                                             ", r2 = " + Num(c.r2, 4) + "): convergence is not guaranteed");
    return {};
  }

  /// Any other class: its certificate's δISS verdict and residuals (docs/models.md).
  static ObserverResult DesignAnyClass(const issmpc::RecurrentModel& model, issmpc::ObserverDesign* design) {
    if (!model.Has(issmpc::ModelCapability::kCertificate)) {
      design->description = "open loop (L = 0): the " + model.Description().label +
                            " simulated alongside the plant; its class offers no certificate, so convergence is not "
                            "guaranteed";
      return {};
    }
    const issmpc::ModelCertificate c = model.Certify();
    design->values = {{"delta_iss", c.delta_iss ? 1.0 : 0.0}};
    std::string residuals;
    for (std::size_t i = 0; i < c.residual_names.size(); ++i) {
      design->values.emplace_back(c.residual_names[i], c.residuals[static_cast<Eigen::Index>(i)]);
      residuals += (i ? ", " : "") + c.residual_names[i] + " = " + Num(c.residuals[static_cast<Eigen::Index>(i)], 4);
    }
    const std::string cls = model.class_name().empty() ? "model" : model.class_name() + " model";
    design->description =
        "open loop (L = 0): the " + cls + " simulated alongside the plant; " +
        (c.delta_iss ? "it is certified delta-ISS (" + residuals + "): the estimation error contracts (docs/models.md)"
                     : "it is NOT certified delta-ISS (" + residuals + "): convergence is not guaranteed");
    return {};
  }

  ObserverResult DoUpdate(const Eigen::VectorXd& u, const Eigen::VectorXd& /*y_measured*/,
                          const Eigen::VectorXd& /*y_hat*/, Eigen::VectorXd* chi) override {
    model().Step(*chi, u, *chi);  // aliasing allowed (model.h); allocation-free
    return {};
  }
};

}  // namespace

ISSMPC_PLUGIN_ENTRY(registrar) {
  issmpc::PluginDescriptor descriptor;
  descriptor.name = "open_loop";
  descriptor.description =
      "Open-loop observer (L = 0 in eq. obsv:model): the model, any class, simulated alongside the plant, measurement "
      "unused";
  registrar.Add<issmpc::Observer, OpenLoopObserver>(std::move(descriptor));
}
