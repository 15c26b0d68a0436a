#pragma once
// A hand-made closed-loop trace for the metric tests: constant input and output, the controller on
// (segment 0, set-point `setpoint`) from sample `first_controlled`, every solve `solved`.
#include <cmath>

#include "issmpc/closed_loop.h"

namespace issmpc::test {

inline ClosedLoopTrace ConstantTrace(int T, double sample_time_s, double u, double y, int first_controlled,
                                     double setpoint) {
  ClosedLoopTrace tr;
  tr.time_s = Eigen::VectorXd::LinSpaced(T, 0.0, (T - 1) * sample_time_s);
  tr.u = Eigen::MatrixXd::Constant(T, 1, u);
  tr.y = Eigen::MatrixXd::Constant(T, 1, y);
  tr.y_hat = tr.y;
  tr.setpoint = Eigen::MatrixXd::Constant(T, 1, NAN);
  tr.segment = Eigen::VectorXi::Constant(T, -1);
  tr.solve_time_s = Eigen::VectorXd::Constant(T, NAN);
  tr.iterations = Eigen::VectorXi::Zero(T);
  tr.status.assign(T, MpcSolveStatus::kSolved);
  tr.fallback.assign(T, 0);
  for (int k = first_controlled; k < T; ++k) {
    tr.segment[k] = 0;
    tr.setpoint(k, 0) = setpoint;
  }
  tr.samples_completed = T;
  return tr;
}

}  // namespace issmpc::test
