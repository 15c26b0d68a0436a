#pragma once
// The quadruple-tank MPC of scenarios/quadruple_tank.yaml for the solver benchmarks: the checked-in
// P− model (scenarios/models/quadruple_tank_lstm_nx7.json: an LSTM of n_x = 7, n_u = n_y = 2, the
// pH model's state size), N = 10, Q = I, R = 5·I, and three problems taken from a closed loop on the
// quadruple_tank plant (lstm_observer, measurement noise 0.01 V, ipopt as the controller, Ts = 5 s),
// as the pH snapshots of mpc_solver_benchmark.cpp are:
//   setpoint_change  the first solve after the set-points move from (6.2, 6.4) V to (7.0, 7.2) V (k = 100)
//   transient        five samples later (k = 105)
//   steady           steady tracking (k = 199, the end of that segment)
// each with the controller's warm start (its plan shifted by one move, the last repeated).
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

#include "bench_util.h"
#include "issmpc/model_file.h"

namespace issmpc::bench {

/// The checked-in P− model with its normalisation.
inline const ModelFile& QuadrupleTankModel() {
  static const ModelFile file =
      LoadAnyModelFile(SourcePath("scenarios/models/quadruple_tank_lstm_nx7.json"), Registry());
  return file;
}

/// The MPC settings of scenarios/quadruple_tank.yaml for the model (defaults Q = I, R = 5·I; the
/// inputs' bounds are the plant's, whose range the normalisation maps to [−1, 1]).
inline MpcSettings QuadrupleTankMpcSettings() {
  MpcSettings s;
  s.horizon_steps = 10;
  const std::string problem = s.Complete(*QuadrupleTankModel().model);
  if (!problem.empty()) throw std::runtime_error("quadruple-tank MPC settings: " + problem);
  return s;
}

struct QuadrupleTankSnapshot {
  const char* name;
  int sample;                 // k of the closed loop
  Eigen::VectorXd chi, warm;  // χ̂(k) and the controller's warm start
  Eigen::VectorXd y_bar;      // the set-points, normalised
};

/// Runs the closed loop (set-points (6.2, 6.4) V from k = 20, (7.0, 7.2) V from k = 100) and records
/// the snapshots.
inline const std::vector<QuadrupleTankSnapshot>& QuadrupleTankSnapshots() {
  static const std::vector<QuadrupleTankSnapshot> shots = [] {
    std::vector<QuadrupleTankSnapshot> s = {
        {"setpoint_change", 100, {}, {}, {}}, {"transient", 105, {}, {}, {}}, {"steady", 199, {}, {}, {}}};
    const ModelFile& file = QuadrupleTankModel();
    const RecurrentModel& model = *file.model;
    const Normalization& norm = file.normalization;
    auto plant = Registry().CreateWithDefaults<Plant>("quadruple_tank");
    auto observer = Registry().CreateWithDefaults<Observer>("lstm_observer");
    if (!observer->Initialize(model, Eigen::VectorXd::Zero(model.state_dim())).ok())
      throw std::runtime_error("lstm_observer refused the quadruple-tank model");
    auto ipopt = MakePlugin<MpcSolver>("ipopt");
    MpcController controller(model, QuadrupleTankMpcSettings(), ipopt.get(), PaperBudget());
    Eigen::VectorXd u = Eigen::Vector2d(3.0, 3.0), x0, u_n, y_n, sp_n;
    if (!plant->SteadyState(u, &x0).ok()) throw std::runtime_error("no quadruple-tank steady state");
    plant->Reset(x0, 0.0);
    norm.NormalizeU(u, &u_n);
    Rng rng(1, 0x50000);
    MpcStepRecord rec;
    const int nu = 2;
    for (int k = 0; k < 200; ++k) {
      Eigen::VectorXd y = plant->Output();
      for (int j = 0; j < y.size(); ++j) y[j] += rng.Normal(0.0, 0.01);
      norm.NormalizeY(y, &y_n);
      if (k == 20 || k == 100) {
        norm.NormalizeY(k == 20 ? Eigen::Vector2d(6.2, 6.4) : Eigen::Vector2d(7.0, 7.2), &sp_n);
        controller.SetSetpoint(sp_n);
      }
      if (k >= 20) {
        for (QuadrupleTankSnapshot& x : s) {
          if (x.sample != k) continue;
          const Eigen::VectorXd& plan = controller.plan();
          const auto nz = plan.size();
          x.chi = observer->state();
          x.warm.resize(nz);
          x.warm.head(nz - nu) = plan.tail(nz - nu);
          x.warm.tail(nu) = plan.tail(nu);
          x.y_bar = sp_n;
        }
        controller.Step(observer->state(), &rec);
        u_n = rec.u;
      }
      observer->Update(u_n, y_n);
      norm.DenormalizeU(u_n, &u);
      const PlantResult r = plant->Advance(u, 5.0);
      if (!r.ok()) throw std::runtime_error("quadruple tank failed at k = " + std::to_string(k) + ": " + r.message);
    }
    return s;
  }();
  return shots;
}

}  // namespace issmpc::bench
