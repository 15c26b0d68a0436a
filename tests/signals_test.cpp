// Excitation signals: the MPRS of docs/paper-notes.md#mprs-holds (levels uniform in the input range, holds uniform in
// [hold_min, hold_max]), steps and constants.
#include "issmpc/signals.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <stdexcept>
#include <cmath>
#include <limits>
#include <set>
#include <string>
#include <vector>

#include "issmpc/error.h"
#include "issmpc/rng.h"

namespace issmpc {
namespace {

MprsOptions PhOptions() {
  MprsOptions o;
  o.level_min = Eigen::VectorXd::Constant(1, 12.5);  // docs/paper-notes.md#ph-input-range: q3 ∈ [12.5, 17] mL/s
  o.level_max = Eigen::VectorXd::Constant(1, 17.0);
  o.hold_min_samples = 30;
  o.hold_max_samples = 100;
  return o;
}

// Lengths of the constant runs of column j (the last run may be cut by the end of the signal).
std::vector<int> RunLengths(const Eigen::MatrixXd& u, int j) {
  std::vector<int> runs;
  int len = 1;
  for (Eigen::Index k = 1; k < u.rows(); ++k) {
    if (u(k, j) == u(k - 1, j)) {
      ++len;
    } else {
      runs.push_back(len);
      len = 1;
    }
  }
  runs.push_back(len);
  return runs;
}

std::set<Eigen::Index> SwitchInstants(const Eigen::MatrixXd& u, int j) {
  std::set<Eigen::Index> s;
  for (Eigen::Index k = 1; k < u.rows(); ++k)
    if (u(k, j) != u(k - 1, j)) s.insert(k);
  return s;
}

std::string ErrorOf(const MprsOptions& o, int num_samples = 100) {
  Rng rng(1);
  try {
    MakeMprs(o, num_samples, &rng);
  } catch (const std::invalid_argument& e) {
    return e.what();
  }
  return "";
}

TEST(Mprs, DefaultsFollowErrata) {
  const MprsOptions o;
  EXPECT_EQ(o.hold_min_samples, 30);
  EXPECT_EQ(o.hold_max_samples, 100);
  EXPECT_EQ(PhOptions().Validate(), "");
}

TEST(Mprs, LevelsWithinBoundsAndSpreadOverTheRange) {
  Rng rng(42);
  const Eigen::MatrixXd u = MakeMprs(PhOptions(), 10000, &rng);
  ASSERT_EQ(u.rows(), 10000);
  ASSERT_EQ(u.cols(), 1);
  EXPECT_GE(u.minCoeff(), 12.5);
  EXPECT_LE(u.maxCoeff(), 17.0);
  // ~150 levels drawn uniformly: they reach close to both ends of the range.
  EXPECT_LT(u.minCoeff(), 12.8);
  EXPECT_GT(u.maxCoeff(), 16.7);
  EXPECT_NEAR(u.mean(), 14.75, 0.4);
}

TEST(Mprs, HoldLengthsWithinRange) {
  Rng rng(7);
  const Eigen::MatrixXd u = MakeMprs(PhOptions(), 20000, &rng);
  const std::vector<int> runs = RunLengths(u, 0);
  ASSERT_GT(runs.size(), 100u);
  double sum = 0;
  int shortest = 1000, longest = 0;
  for (size_t i = 0; i + 1 < runs.size(); ++i) {  // the last run is cut by the end of the signal
    EXPECT_GE(runs[i], 30) << "run " << i;
    EXPECT_LE(runs[i], 100) << "run " << i;
    sum += runs[i];
    shortest = std::min(shortest, runs[i]);
    longest = std::max(longest, runs[i]);
  }
  EXPECT_LE(runs.back(), 100);
  // Uniform in [30, 100]: mean 65, and both ends are reached over ~300 holds.
  EXPECT_NEAR(sum / static_cast<double>(runs.size() - 1), 65.0, 4.0);
  EXPECT_LE(shortest, 32);
  EXPECT_GE(longest, 98);
}

TEST(Mprs, FixedHoldGivesEqualRuns) {
  MprsOptions o = PhOptions();
  o.hold_min_samples = o.hold_max_samples = 25;
  Rng rng(3);
  const Eigen::MatrixXd u = MakeMprs(o, 1010, &rng);
  const std::vector<int> runs = RunLengths(u, 0);
  ASSERT_EQ(runs.size(), 41u);
  for (size_t i = 0; i + 1 < runs.size(); ++i) EXPECT_EQ(runs[i], 25);
  EXPECT_EQ(runs.back(), 10);
}

TEST(Mprs, HoldOfOneSampleChangesEverySample) {
  MprsOptions o = PhOptions();
  o.hold_min_samples = o.hold_max_samples = 1;
  Rng rng(5);
  const Eigen::MatrixXd u = MakeMprs(o, 200, &rng);
  EXPECT_EQ(SwitchInstants(u, 0).size(), 199u);
}

TEST(Mprs, EqualBoundsGiveAConstant) {
  MprsOptions o = PhOptions();
  o.level_max = o.level_min;
  Rng rng(5);
  const Eigen::MatrixXd u = MakeMprs(o, 300, &rng);
  EXPECT_TRUE((u.array() == 12.5).all());
}

TEST(Mprs, SameSeedGivesIdenticalSignal) {
  Rng a(2024), b(2024);
  const Eigen::MatrixXd ua = MakeMprs(PhOptions(), 3000, &a);
  const Eigen::MatrixXd ub = MakeMprs(PhOptions(), 3000, &b);
  EXPECT_TRUE(ua == ub);
  // The same seed on another stream (another experiment) gives another signal.
  Rng c(2024, 1);
  EXPECT_FALSE(ua == MakeMprs(PhOptions(), 3000, &c));
}

TEST(Mprs, DifferentSeedGivesDifferentSignal) {
  Rng a(1), b(2);
  const Eigen::MatrixXd ua = MakeMprs(PhOptions(), 3000, &a);
  const Eigen::MatrixXd ub = MakeMprs(PhOptions(), 3000, &b);
  EXPECT_FALSE(ua == ub);
  EXPECT_NE(ua(0, 0), ub(0, 0));
  EXPECT_NE(SwitchInstants(ua, 0), SwitchInstants(ub, 0));
}

TEST(Mprs, ChannelsAreIndependent) {
  MprsOptions o;
  o.level_min = Eigen::Vector2d(0.0, 10.0);
  o.level_max = Eigen::Vector2d(1.0, 20.0);
  o.hold_min_samples = 30;
  o.hold_max_samples = 100;
  Rng rng(11);
  const Eigen::MatrixXd u = MakeMprs(o, 10000, &rng);
  ASSERT_EQ(u.cols(), 2);
  // Each channel in its own range.
  EXPECT_GE(u.col(0).minCoeff(), 0.0);
  EXPECT_LE(u.col(0).maxCoeff(), 1.0);
  EXPECT_GE(u.col(1).minCoeff(), 10.0);
  EXPECT_LE(u.col(1).maxCoeff(), 20.0);
  // Switching instants are drawn per channel: few coincide (a common grid would make them all coincide).
  const std::set<Eigen::Index> s0 = SwitchInstants(u, 0), s1 = SwitchInstants(u, 1);
  ASSERT_GT(s0.size(), 100u);
  ASSERT_GT(s1.size(), 100u);
  int common = 0;
  for (Eigen::Index k : s0) common += static_cast<int>(s1.count(k));
  EXPECT_LT(common, static_cast<int>(s0.size()) / 5);
  // Levels are uncorrelated across channels.
  const Eigen::ArrayXd a = u.col(0).array() - u.col(0).mean(), b = u.col(1).array() - u.col(1).mean();
  const double corr = (a * b).sum() / std::sqrt((a * a).sum() * (b * b).sum());
  EXPECT_LT(std::abs(corr), 0.2);
  // Hold lengths hold per channel too.
  for (int j = 0; j < 2; ++j) {
    const std::vector<int> runs = RunLengths(u, j);
    for (size_t i = 0; i + 1 < runs.size(); ++i) {
      EXPECT_GE(runs[i], 30);
      EXPECT_LE(runs[i], 100);
    }
  }
}

TEST(Mprs, InvalidOptionsAreRejectedWithAMessage) {
  MprsOptions o = PhOptions();
  o.level_min = Eigen::VectorXd();
  EXPECT_NE(o.Validate().find("one value per input"), std::string::npos) << o.Validate();
  EXPECT_NE(ErrorOf(o).find("one value per input"), std::string::npos);

  o = PhOptions();
  o.level_max = Eigen::Vector2d(1, 2);
  EXPECT_NE(o.Validate().find("level_min has 1 values but level_max has 2"), std::string::npos) << o.Validate();

  o = PhOptions();
  o.level_min(0) = std::numeric_limits<double>::quiet_NaN();
  EXPECT_NE(o.Validate().find("level_min[0] = nan is not finite"), std::string::npos) << o.Validate();

  o = PhOptions();
  o.level_max(0) = std::numeric_limits<double>::infinity();
  EXPECT_NE(o.Validate().find("level_max[0] = inf is not finite"), std::string::npos) << o.Validate();

  o = PhOptions();
  o.level_max(0) = 10.0;
  EXPECT_NE(o.Validate().find("level_max[0] = 10 is below level_min[0] = 12.5"), std::string::npos) << o.Validate();

  o = PhOptions();
  o.hold_min_samples = 0;
  EXPECT_NE(o.Validate().find("hold_min_samples = 0 must be >= 1"), std::string::npos) << o.Validate();

  o = PhOptions();
  o.hold_max_samples = 20;
  EXPECT_NE(o.Validate().find("hold_max_samples = 20 is below hold_min_samples = 30"), std::string::npos)
      << o.Validate();
  // MakeMprs throws std::invalid_argument carrying exactly the Validate message.
  EXPECT_EQ(ErrorOf(o), o.Validate());

  EXPECT_NE(ErrorOf(PhOptions(), 0).find("num_samples = 0 must be >= 1"), std::string::npos);
  EXPECT_NE(ErrorOf(PhOptions(), -5).find("num_samples = -5"), std::string::npos);
}

TEST(Step, SwitchesAtTheStepSample) {
  const Eigen::MatrixXd u = MakeStep(Eigen::Vector2d(15.6, 1.0), Eigen::Vector2d(16.6, 2.0), 3, 6);
  ASSERT_EQ(u.rows(), 6);
  ASSERT_EQ(u.cols(), 2);
  for (int k = 0; k < 6; ++k) {
    EXPECT_EQ(u(k, 0), k < 3 ? 15.6 : 16.6);
    EXPECT_EQ(u(k, 1), k < 3 ? 1.0 : 2.0);
  }
  // A step outside the signal clamps: all 'after' or all 'before'.
  EXPECT_TRUE(
      (MakeStep(Eigen::VectorXd::Constant(1, 1.0), Eigen::VectorXd::Constant(1, 2.0), -4, 5).array() == 2.0).all());
  EXPECT_TRUE(
      (MakeStep(Eigen::VectorXd::Constant(1, 1.0), Eigen::VectorXd::Constant(1, 2.0), 9, 5).array() == 1.0).all());
  EXPECT_EQ(MakeStep(Eigen::VectorXd::Constant(1, 1.0), Eigen::VectorXd::Constant(1, 2.0), 0, 0).rows(), 0);
}

TEST(Step, RejectsMismatchedSizes) {
  try {
    MakeStep(Eigen::VectorXd::Constant(1, 1.0), Eigen::Vector2d(1, 2), 3, 6);
    FAIL() << "expected std::invalid_argument";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("'before' has 1 values but 'after' has 2"), std::string::npos) << e.what();
  }
  EXPECT_THROW(MakeStep(Eigen::VectorXd::Constant(1, 1.0), Eigen::VectorXd::Constant(1, 1.0), 0, -1),
               std::invalid_argument);
}

TEST(Constant, RepeatsTheValue) {
  const Eigen::MatrixXd u = MakeConstant(Eigen::Vector2d(14.75, -1.0), 4);
  ASSERT_EQ(u.rows(), 4);
  ASSERT_EQ(u.cols(), 2);
  EXPECT_TRUE((u.col(0).array() == 14.75).all());
  EXPECT_TRUE((u.col(1).array() == -1.0).all());
  EXPECT_THROW(MakeConstant(Eigen::Vector2d(1, 2), -1), std::invalid_argument);
}

}  // namespace
}  // namespace issmpc
