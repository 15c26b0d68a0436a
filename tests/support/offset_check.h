#pragma once
// The offset-free check every observer with a disturbance model of its own passes (tests/ukf_test.cpp,
// tests/mhe_test.cpp): the model is its own plant, at its steady state under u = 0.2, and the measurement
// carries a constant offset d = 0.05 (normalised, no noise); the observer on [χ; d], started at the true
// state, must find d̂ = 0.05 within 1e-3 and keep χ̂ within 0.02 of the model's trajectory (as the EKF does,
// tests/offset_free_test.cpp).
#include <Eigen/Core>

#include <gtest/gtest.h>

#include "issmpc/model.h"
#include "issmpc/observer.h"

namespace issmpc::test {

inline void ExpectFindsAConstantOutputOffset(Observer* observer, const RecurrentModel& model) {
  const Eigen::VectorXd u = Eigen::VectorXd::Constant(1, 0.2);
  Eigen::VectorXd chi = Eigen::VectorXd::Zero(model.state_dim()), y(1), next(chi.size());
  for (int k = 0; k < 500; ++k) {  // to the model's steady state for u
    model.Step(chi, u, next);
    chi = next;
  }
  ASSERT_TRUE(observer->Initialize(model, chi).ok());
  EXPECT_FALSE(observer->estimates_output_disturbance());
  ASSERT_TRUE(observer->EnableOutputDisturbance().ok());
  EXPECT_TRUE(observer->estimates_output_disturbance());
  const double d = 0.05;
  for (int k = 0; k < 300; ++k) {
    model.Output(chi, y);
    const ObserverResult r = observer->Update(u, y + Eigen::VectorXd::Constant(1, d));
    ASSERT_TRUE(r.ok()) << "sample " << k << ": " << r.message;
    model.Step(chi, u, next);
    chi = next;
  }
  EXPECT_NEAR(observer->output_disturbance()[0], d, 1e-3);
  EXPECT_LT((observer->state() - chi).lpNorm<Eigen::Infinity>(), 0.02);
}

}  // namespace issmpc::test
