// External check of the plant/ph_reactor plugin against the authors' own pH data set
// (../shared/data/Dataset_6000.mat, from bonassifabio/learning-rrn-observers-cdc24; see
// docs/paper-notes.md#dataset-6000). Replaying the recorded input U_test from the steady state of its first
// sample at Ts = 10 s must reproduce the recorded pH Y_test with an RMS error of at most 0.08 pH after a
// 100-sample washout (the data set's documentation quotes about 0.03–0.05 pH; the recording carries noise of std
// 0.02 on both u and y, docs/paper-notes.md#noise-variance, so even a perfect model cannot reach 0).
// The suite is named after the plugin (ph_reactor_replay) so that `ctest -R ph` selects these tests.
#include <cmath>
#include <iostream>
#include <string>

#include <Eigen/Core>

#include "issmpc/dataset.h"
#include "issmpc/plant.h"
#include "issmpc/simulation.h"
#include "test_util.h"

namespace {

double RmsAfter(const Eigen::VectorXd& a, const Eigen::VectorXd& b, int washout) {
  const Eigen::Index n = a.size() - washout;
  return std::sqrt((a.tail(n) - b.tail(n)).squaredNorm() / static_cast<double>(n));
}

TEST(ph_reactor_replay, ReproducesDataset6000TestSplit) {
  ISSMPC_REQUIRE_SHARED_DATA(path, "Dataset_6000.mat");
  const issmpc::Dataset data = issmpc::LoadDataset(path);
  ASSERT_FALSE(data.test.empty());
  const issmpc::Experiment& e = data.test[0];
  ASSERT_EQ(e.u.cols(), 1);
  ASSERT_EQ(e.y.cols(), 1);
  ASSERT_EQ(e.u.rows(), e.y.rows());
  constexpr int kWashout = 100;
  ASSERT_GT(e.num_samples(), kWashout + 100);
  EXPECT_DOUBLE_EQ(data.sample_time_s, 10.0);

  auto plant = issmpc::test::BuildRegistry().CreateWithDefaults<issmpc::Plant>("ph_reactor");
  Eigen::VectorXd x0;
  const issmpc::PlantResult ss = plant->SteadyState(e.u.row(0).transpose(), &x0);
  ASSERT_TRUE(ss.ok()) << ss.message;
  ASSERT_TRUE(plant->Reset(x0).ok());

  const issmpc::SampledRun run = issmpc::SimulateSampled(*plant, e.u, 10.0);
  ASSERT_TRUE(run.result.ok()) << run.result.message;
  ASSERT_EQ(run.samples_completed, e.num_samples());
  ASSERT_TRUE(run.y_clean.allFinite());

  const Eigen::VectorXd y_sim = run.y_clean.col(0);
  const Eigen::VectorXd y_rec = e.y.col(0);
  const double rms = RmsAfter(y_sim, y_rec, kWashout);
  // For information: the same comparison with the simulation shifted one sample either way, which
  // shows the sampling convention of the recording agrees with SimulateSampled's.
  const Eigen::Index n = y_sim.size();
  const double rms_lag = RmsAfter(y_sim.head(n - 1), y_rec.tail(n - 1), kWashout);
  const double rms_lead = RmsAfter(y_sim.tail(n - 1), y_rec.head(n - 1), kWashout);
  std::cout << "Dataset_6000 U_test/Y_test replay (" << n << " samples, washout " << kWashout
            << "): RMS error = " << rms << " pH (shifted: y_sim(k) vs y(k+1) " << rms_lag << ", y_sim(k+1) vs y(k) "
            << rms_lead << "); recorded pH range [" << y_rec.minCoeff() << ", " << y_rec.maxCoeff() << "]\n";
  ::testing::Test::RecordProperty("replay_rms_ph", std::to_string(rms));
  EXPECT_LE(rms, 0.08);
}

}  // namespace
