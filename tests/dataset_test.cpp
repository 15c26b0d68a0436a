// The Dataset type: splits, min–max normalisation (docs/paper-notes.md#normalisation), validation messages, summaries.
#include "issmpc/dataset.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <string>

#include "issmpc/error.h"

namespace issmpc {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kInf = std::numeric_limits<double>::infinity();

Experiment MakeExperiment(int T, double u0, double y0) {
  Experiment e;
  e.u.resize(T, 1);
  e.y.resize(T, 1);
  for (int k = 0; k < T; ++k) {
    e.u(k, 0) = u0 + 0.01 * k;
    e.y(k, 0) = y0 + std::sin(0.1 * k);
  }
  return e;
}

// A valid SISO data set: 2 train, 1 validation, 1 test experiment.
Dataset MakeDataset() {
  Dataset d;
  d.input_names = {"q3"};
  d.output_names = {"pH"};
  d.train = {MakeExperiment(50, 13.0, 7.0), MakeExperiment(40, 14.0, 7.5)};
  d.validation = {MakeExperiment(30, 15.0, 8.0)};
  d.test = {MakeExperiment(20, 16.0, 6.5)};
  return d;
}

std::string ValidateError(const Dataset& d, const std::string& source = "data.mat") {
  try {
    d.Validate(source);
  } catch (const InputError& e) {
    return e.what();
  }
  return "";
}

#define EXPECT_CONTAINS(haystack, needle)                                                                       \
  do {                                                                                                          \
    const std::string h_ = (haystack);                                                                          \
    EXPECT_NE(h_.find(needle), std::string::npos) << "message: '" << h_ << "'\nexpected: '" << (needle) << "'"; \
  } while (0)

TEST(Split, Names) {
  EXPECT_STREQ(ToString(Split::kTrain), "train");
  EXPECT_STREQ(ToString(Split::kValidation), "validation");
  EXPECT_STREQ(ToString(Split::kTest), "test");
  Dataset d = MakeDataset();
  EXPECT_EQ(&d.split(Split::kTrain), &d.train);
  EXPECT_EQ(&d.split(Split::kValidation), &d.validation);
  EXPECT_EQ(&d.split(Split::kTest), &d.test);
  const Dataset& c = d;
  EXPECT_EQ(&c.split(Split::kTest), &d.test);
}

TEST(Normalization, MapsTheRangeToMinusOneOne) {
  Normalization n;
  n.u_min = Eigen::VectorXd::Constant(1, 12.5);
  n.u_max = Eigen::VectorXd::Constant(1, 17.0);
  n.y_min = Eigen::Vector2d(5.9, 0.0);
  n.y_max = Eigen::Vector2d(9.2, 10.0);
  ASSERT_TRUE(n.valid());
  Eigen::MatrixXd u(3, 1);
  u << 12.5, 14.75, 17.0;
  const Eigen::MatrixXd un = n.NormalizeU(u);
  EXPECT_DOUBLE_EQ(un(0), -1.0);
  EXPECT_NEAR(un(1), 0.0, 1e-15);
  EXPECT_DOUBLE_EQ(un(2), 1.0);
  Eigen::MatrixXd y(2, 2);
  y << 5.9, 0.0, 9.2, 2.5;
  const Eigen::MatrixXd yn = n.NormalizeY(y);
  EXPECT_DOUBLE_EQ(yn(0, 0), -1.0);
  EXPECT_DOUBLE_EQ(yn(1, 0), 1.0);
  EXPECT_DOUBLE_EQ(yn(0, 1), -1.0);
  EXPECT_DOUBLE_EQ(yn(1, 1), -0.5);
}

TEST(Normalization, RoundTrip) {
  Normalization n;
  n.u_min = Eigen::Vector2d(12.5, -3.0);
  n.u_max = Eigen::Vector2d(17.0, 3.0);
  n.y_min = Eigen::VectorXd::Constant(1, 5.9);
  n.y_max = Eigen::VectorXd::Constant(1, 9.2);
  const Eigen::MatrixXd u = Eigen::MatrixXd::Random(100, 2) * 5.0 + Eigen::MatrixXd::Constant(100, 2, 14.0);
  EXPECT_LT((n.DenormalizeU(n.NormalizeU(u)) - u).cwiseAbs().maxCoeff(), 1e-12);
  const Eigen::MatrixXd yn = Eigen::MatrixXd::Random(50, 1);
  EXPECT_LT((n.NormalizeY(n.DenormalizeY(yn)) - yn).cwiseAbs().maxCoeff(), 1e-12);
  // Denormalising ±1 gives back the range ends.
  Eigen::MatrixXd ends(2, 1);
  ends << -1.0, 1.0;
  EXPECT_NEAR(n.DenormalizeY(ends)(0), 5.9, 1e-15);
  EXPECT_NEAR(n.DenormalizeY(ends)(1), 9.2, 1e-15);
}

TEST(Normalization, ChannelCountMismatchThrows) {
  Normalization n;
  n.u_min = Eigen::VectorXd::Constant(1, 12.5);
  n.u_max = Eigen::VectorXd::Constant(1, 17.0);
  try {
    n.NormalizeU(Eigen::MatrixXd::Zero(3, 2));
    FAIL();
  } catch (const InputError& e) {
    EXPECT_CONTAINS(e.what(), "the signal has 2 columns");
  }
  EXPECT_THROW(n.NormalizeY(Eigen::MatrixXd::Zero(3, 1)), InputError);  // y range not set
}

TEST(Normalization, Valid) {
  Normalization n;
  EXPECT_FALSE(n.valid());  // nothing set
  n.u_min = Eigen::VectorXd::Constant(1, 12.5);
  n.u_max = Eigen::VectorXd::Constant(1, 17.0);
  n.y_min = Eigen::VectorXd::Constant(1, 6.0);
  n.y_max = Eigen::VectorXd::Constant(1, 9.0);
  EXPECT_TRUE(n.valid());
  Normalization m = n;
  m.u_max = Eigen::Vector2d(17, 18);
  EXPECT_FALSE(m.valid());  // sizes differ
  m = n;
  m.y_max(0) = 6.0;
  EXPECT_FALSE(m.valid());  // max == min
  m = n;
  m.u_max(0) = 10.0;
  EXPECT_FALSE(m.valid());  // max < min
  m = n;
  m.y_min(0) = kNaN;
  EXPECT_FALSE(m.valid());
  m = n;
  m.u_max(0) = kInf;
  EXPECT_FALSE(m.valid());
}

TEST(FitNormalization, UsesTheGivenInputRangeAndTheTrainingOutputOnly) {
  Dataset d = MakeDataset();
  d.validation[0].y(3, 0) = 100.0;  // must not leak into the normalisation
  d.test[0].y(2, 0) = -100.0;
  d.FitNormalization(Eigen::VectorXd::Constant(1, 12.5), Eigen::VectorXd::Constant(1, 17.0));
  const Normalization& n = d.normalization;
  EXPECT_EQ(n.u_min(0), 12.5);
  EXPECT_EQ(n.u_max(0), 17.0);
  const double y_lo = std::min(d.train[0].y.minCoeff(), d.train[1].y.minCoeff());
  const double y_hi = std::max(d.train[0].y.maxCoeff(), d.train[1].y.maxCoeff());
  EXPECT_EQ(n.y_min(0), y_lo);
  EXPECT_EQ(n.y_max(0), y_hi);
  EXPECT_GT(y_hi - y_lo, 1.5);
  EXPECT_TRUE(n.valid());
  // The training output spans exactly [−1, 1] after normalisation.
  double lo = 1e9, hi = -1e9;
  for (const Experiment& e : d.train) {
    lo = std::min(lo, n.NormalizeY(e.y).minCoeff());
    hi = std::max(hi, n.NormalizeY(e.y).maxCoeff());
  }
  EXPECT_DOUBLE_EQ(lo, -1.0);
  EXPECT_DOUBLE_EQ(hi, 1.0);
}

TEST(FitNormalization, RejectsBadRangesAndUnusableTrainingOutput) {
  Dataset d = MakeDataset();
  try {
    d.FitNormalization(Eigen::VectorXd::Constant(1, 17.0), Eigen::VectorXd::Constant(1, 12.5));
    FAIL();
  } catch (const InputError& e) {
    EXPECT_CONTAINS(e.what(), "input range of 'q3': [17, 12.5]");
  }
  try {
    d.FitNormalization(Eigen::Vector2d(1, 2), Eigen::Vector2d(3, 4));
    FAIL();
  } catch (const InputError& e) {
    EXPECT_CONTAINS(e.what(), "u_min has 2 and u_max has 2 values but the data set has 1 input");
  }
  Dataset c = MakeDataset();
  for (Experiment& e : c.train) e.y.setConstant(7.0);
  try {
    c.FitNormalization(Eigen::VectorXd::Constant(1, 12.5), Eigen::VectorXd::Constant(1, 17.0));
    FAIL();
  } catch (const InputError& e) {
    EXPECT_CONTAINS(e.what(), "training output 'pH' is constant (7)");
  }
  Dataset empty = MakeDataset();
  empty.train.clear();
  EXPECT_THROW(empty.FitNormalization(Eigen::VectorXd::Constant(1, 12.5), Eigen::VectorXd::Constant(1, 17.0)),
               InputError);
}

TEST(Validate, AcceptsAValidDataSet) {
  EXPECT_EQ(ValidateError(MakeDataset()), "");
  Dataset d = MakeDataset();
  d.train[0].y_clean = d.train[0].y;  // a clean output of the right size is fine
  EXPECT_EQ(ValidateError(d), "");
}

TEST(Validate, EmptySplitSaysWhich) {
  for (Split s : {Split::kTrain, Split::kValidation, Split::kTest}) {
    Dataset d = MakeDataset();
    d.split(s).clear();
    const std::string msg = ValidateError(d, "runs/x/dataset.csv");
    EXPECT_CONTAINS(msg, "runs/x/dataset.csv: the " + std::string(ToString(s)) + " split is empty");
  }
}

TEST(Validate, LengthMismatchBetweenUAndY) {
  Dataset d = MakeDataset();
  d.test[0] = MakeExperiment(2500, 15.0, 7.0);
  d.test[0].y.conservativeResize(2499, 1);
  EXPECT_CONTAINS(ValidateError(d), "data.mat: test experiment 0: U_test has 2500 samples but Y_test has 2499");
  Dataset v = MakeDataset();
  v.validation.push_back(MakeExperiment(10, 15.0, 7.0));
  v.validation[1].u.conservativeResize(9, 1);
  EXPECT_CONTAINS(ValidateError(v), "validation experiment 1: U_val has 9 samples but Y_val has 10");
}

TEST(Validate, ColumnCountsMustMatchTheNames) {
  Dataset d = MakeDataset();
  d.train[1].u = Eigen::MatrixXd::Ones(40, 2);
  EXPECT_CONTAINS(ValidateError(d), "train experiment 1: U_train has 2 columns but the data set has 1 input ('q3')");
  Dataset y = MakeDataset();
  y.output_names = {"pH", "h"};
  EXPECT_CONTAINS(ValidateError(y),
                  "train experiment 0: Y_train has 1 column but the data set has 2 outputs ('pH', 'h')");
  Dataset none = MakeDataset();
  none.input_names.clear();
  EXPECT_CONTAINS(ValidateError(none), "at least one input and one output name");
}

TEST(Validate, CleanOutputOfWrongLength) {
  Dataset d = MakeDataset();
  d.validation[0].y_clean = Eigen::MatrixXd::Ones(29, 1);
  EXPECT_CONTAINS(ValidateError(d), "validation experiment 0: Y_val_clean has 29 samples but Y_val has 30");
  Dataset c = MakeDataset();
  c.test[0].y_clean = Eigen::MatrixXd::Ones(20, 3);
  EXPECT_CONTAINS(ValidateError(c), "test experiment 0: Y_test_clean has 3 columns");
}

TEST(Validate, NonFiniteValuesNameSplitExperimentSampleAndVariable) {
  Dataset d = MakeDataset();
  d.train[1].y(17, 0) = kNaN;
  EXPECT_CONTAINS(ValidateError(d), "data.mat: train experiment 1: Y_train is NaN at sample 17 (output 'pH')");
  Dataset u = MakeDataset();
  u.test[0].u(4, 0) = kInf;
  u.test[0].u(9, 0) = kNaN;  // the first bad sample is reported
  EXPECT_CONTAINS(ValidateError(u), "test experiment 0: U_test is +Inf at sample 4 (input 'q3')");
  Dataset c = MakeDataset();
  c.validation[0].y_clean = c.validation[0].y;
  c.validation[0].y_clean(0, 0) = -kInf;
  EXPECT_CONTAINS(ValidateError(c), "validation experiment 0: Y_val_clean is -Inf at sample 0 (output 'pH')");
  // MIMO: the channel is named too.
  Dataset m = MakeDataset();
  m.input_names = {"q1", "q3"};
  for (Split s : {Split::kTrain, Split::kValidation, Split::kTest})
    for (Experiment& e : m.split(s)) e.u = Eigen::MatrixXd::Ones(e.y.rows(), 2);
  m.validation[0].u(5, 1) = kNaN;
  m.validation[0].u(6, 0) = kNaN;
  EXPECT_CONTAINS(ValidateError(m), "U_val is NaN at sample 5 (input 'q3', column 1)");
}

TEST(Validate, ZeroLengthExperiment) {
  Dataset d = MakeDataset();
  d.validation[0] = Experiment();
  d.validation[0].u.resize(0, 1);
  d.validation[0].y.resize(0, 1);
  EXPECT_CONTAINS(ValidateError(d), "data.mat: validation experiment 0: the experiment has no samples");
}

TEST(Validate, SampleTime) {
  Dataset d = MakeDataset();
  d.sample_time_s = 0.0;
  EXPECT_CONTAINS(ValidateError(d), "sample time 0 s must be positive");
}

TEST(Summarize, CountsAndRanges) {
  const Dataset d = MakeDataset();
  const SplitSummary s = Summarize(d.train);
  EXPECT_EQ(s.experiments, 2);
  EXPECT_EQ(s.samples, 90);
  EXPECT_DOUBLE_EQ(s.u_min(0), 13.0);
  EXPECT_DOUBLE_EQ(s.u_max(0), 14.0 + 0.01 * 39);
  EXPECT_DOUBLE_EQ(s.y_min(0), std::min(d.train[0].y.minCoeff(), d.train[1].y.minCoeff()));
  EXPECT_DOUBLE_EQ(s.y_max(0), std::max(d.train[0].y.maxCoeff(), d.train[1].y.maxCoeff()));
  const SplitSummary e = Summarize({});
  EXPECT_EQ(e.experiments, 0);
  EXPECT_EQ(e.samples, 0);
  EXPECT_EQ(e.u_min.size(), 0);
}

}  // namespace
}  // namespace issmpc
