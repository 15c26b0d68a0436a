// The data set as a .mat file (framework/src/data/dataset_mat.cpp), looked at from inside with the MATIO
// wrapper: the variables dataset.h documents, in their order, with experiments as columns; what is left
// out when it cannot be written; and a file that issmpc did not write (as the authors' Dataset_6000.mat
// was not) read with the options' names and sample time.
#include <gtest/gtest.h>

#include <algorithm>
#include <stdexcept>
#include <string>
#include <vector>

#include "dataset_formats.h"
#include "issmpc/error.h"
#include "matio_file.h"
#include "test_util.h"

namespace issmpc::internal {
namespace {

// Experiment e of a split: T samples of a staircase input and a ramp output, distinct per experiment.
Experiment Staircase(int samples, int e, bool clean) {
  Experiment x;
  x.u = Eigen::VectorXd::LinSpaced(samples, 12.5 + e, 17.0 - e);
  x.y = Eigen::VectorXd::LinSpaced(samples, 6.0 + 0.25 * e, 8.0);
  if (clean) x.y_clean = x.y.array() + 0.001;
  return x;
}

Dataset TwoExperimentsPerSplit() {
  Dataset d;
  d.sample_time_s = 15;
  for (int e = 0; e < 2; ++e) {
    d.train.push_back(Staircase(9, e, true));
    d.validation.push_back(Staircase(5, e, e == 0));  // one experiment without a clean output
    d.test.push_back(Staircase(4, e, false));
  }
  d.FitNormalization(Eigen::VectorXd::Constant(1, 12.5), Eigen::VectorXd::Constant(1, 17));
  return d;
}

Eigen::MatrixXd Values(MatioReader* file, const std::string& name) {
  const MatVariable v = file->Read(name);
  EXPECT_EQ(v.dims.size(), 2u) << name;
  if (v.dims.size() != 2) return {};
  return Eigen::Map<const Eigen::MatrixXd>(v.values.data(), static_cast<Eigen::Index>(v.dims[0]),
                                           static_cast<Eigen::Index>(v.dims[1]));
}

TEST(DatasetMat, WritesTheDocumentedVariablesInOrder) {
  const std::string path = test::TempDir("dataset-mat-layout") + "/d.mat";
  const Dataset d = TwoExperimentsPerSplit();
  SaveMatDataset(d, path);
  MatioReader file(path);
  // Y_val_clean is absent: a split's clean output is written only when every experiment has one.
  EXPECT_EQ(file.names(), (std::vector<std::string>{"U_train", "Y_train", "U_val", "Y_val", "U_test", "Y_test",
                                                    "Y_train_clean", "U_min", "U_max", "Y_min", "Y_max", "Ts"}));
  const Eigen::MatrixXd u_train = Values(&file, "U_train");
  ASSERT_EQ(u_train.rows(), 9);
  ASSERT_EQ(u_train.cols(), 2);  // T × E: one column per experiment
  EXPECT_EQ(u_train.col(1), d.train[1].u.col(0));
  EXPECT_EQ(Values(&file, "Y_test").col(0), d.test[0].y.col(0));
  EXPECT_EQ(Values(&file, "Y_train_clean").col(1), d.train[1].y_clean.col(0));
  EXPECT_EQ(Values(&file, "U_max"), Eigen::MatrixXd::Constant(1, 1, 17));
  EXPECT_EQ(Values(&file, "Y_min"), Eigen::MatrixXd::Constant(1, 1, 6));  // the lowest training output
  EXPECT_EQ(Values(&file, "Ts"), Eigen::MatrixXd::Constant(1, 1, 15));
}

TEST(DatasetMat, LeavesOutARangeThatCannotNormalise) {
  const std::string path = test::TempDir("dataset-mat-range") + "/d.mat";
  Dataset d = TwoExperimentsPerSplit();
  d.normalization.u_max = d.normalization.u_min;  // max = min: no interval
  SaveMatDataset(d, path);
  {
    MatioReader file(path);
    EXPECT_FALSE(file.Has("U_min"));
    EXPECT_FALSE(file.Has("U_max"));
    EXPECT_TRUE(file.Has("Y_min"));
  }
  // Read back, the input range is the training input's (LoadDataset's documentation).
  const Dataset back = LoadMatDataset(path, {});
  EXPECT_EQ(back.normalization.u_min(0), std::min(d.train[0].u.minCoeff(), d.train[1].u.minCoeff()));
  EXPECT_EQ(back.normalization.u_max(0), std::max(d.train[0].u.maxCoeff(), d.train[1].u.maxCoeff()));
}

TEST(DatasetMat, ReadsAFileIssmpcDidNotWriteWithTheOptionsNames) {
  const std::string path = test::TempDir("dataset-mat-foreign") + "/d.mat";
  const Eigen::MatrixXd u = (Eigen::MatrixXd(3, 2) << 13, 14, 15, 16, 12.5, 17).finished();
  const Eigen::MatrixXd y = (Eigen::MatrixXd(3, 2) << 6, 7, 8, 7.5, 6.5, 7.25).finished();
  // No Ts, no clean outputs, no output range: the only scalars are U_min and U_max.
  WriteMatV5(path, {{"Y_test", y},
                    {"U_test", u},
                    {"U_train", u},
                    {"Y_train", y},
                    {"U_val", u},
                    {"Y_val", y},
                    {"U_min", Eigen::MatrixXd::Constant(1, 1, 12)},
                    {"U_max", Eigen::MatrixXd::Constant(1, 1, 18)}});
  DatasetImportOptions options;
  options.sample_time_s = 30;
  options.input_name = "q3";
  options.output_name = "pH";
  const Dataset d = LoadMatDataset(path, options);
  EXPECT_EQ(d.sample_time_s, 30);
  EXPECT_EQ(d.input_names, std::vector<std::string>{"q3"});
  EXPECT_EQ(d.output_names, std::vector<std::string>{"pH"});
  ASSERT_EQ(d.train.size(), 2u);
  EXPECT_EQ(d.train[1].u, u.col(1));
  EXPECT_EQ(d.validation[0].y, y.col(0));
  EXPECT_FALSE(d.test[0].has_clean_output());
  EXPECT_EQ(d.normalization.u_min(0), 12);  // from the file
  EXPECT_EQ(d.normalization.u_max(0), 18);
  EXPECT_EQ(d.normalization.y_min(0), 6);  // fitted on the training output
  EXPECT_EQ(d.normalization.y_max(0), 8);
}

// Two inputs and two outputs (the quadruple tank's): a T × E × n array per split and signal, channel j
// of experiment e at (:, e, j), 1 × n ranges; read back channel for channel, with the options' names.
TEST(DatasetMat, HoldsSeveralChannelsAsAThirdDimension) {
  const std::string path = test::TempDir("dataset-mat-mimo") + "/d.mat";
  Dataset d;
  d.sample_time_s = 5;
  d.input_names = {"v1", "v2"};
  d.output_names = {"y1", "y2"};
  auto experiment = [](int e) {
    Experiment x;
    x.u.resize(6, 2);
    x.y.resize(6, 2);
    for (int k = 0; k < 6; ++k) {
      x.u.row(k) << 1.5 + 0.1 * k + 0.3 * e, 3.7 - 0.1 * k - 0.2 * e;  // distinct per sample, channel, experiment
      x.y.row(k) << 6 + 0.01 * k + 0.5 * e, 7 - 0.02 * k - 0.1 * e;
    }
    x.y_clean = x.y.array() + 0.001;
    return x;
  };
  d.train = {experiment(0), experiment(1)};
  d.validation = {experiment(2)};
  d.test = {experiment(3)};
  d.FitNormalization(Eigen::Vector2d(1.5, 1.5), Eigen::Vector2d(3.7, 3.7));
  SaveMatDataset(d, path);
  {
    MatioReader file(path);
    const MatVariable u = file.Read("U_train");
    EXPECT_EQ(u.dims, (std::vector<std::size_t>{6, 2, 2}));  // T × E × n_u
    // (k, e, j) at k + T (e + E j): input 2 of experiment 1 at sample 3.
    EXPECT_EQ(u.values[3 + 6 * (1 + 2 * 1)], d.train[1].u(3, 1));
    EXPECT_EQ(file.Read("U_max").dims, (std::vector<std::size_t>{1, 2}));
  }
  DatasetImportOptions options;
  options.input_names = {"v1", "v2"};
  options.output_names = {"y1", "y2"};
  const Dataset back = LoadMatDataset(path, options);
  EXPECT_EQ(back.input_names, d.input_names);
  EXPECT_EQ(back.output_names, d.output_names);
  ASSERT_EQ(back.train.size(), 2u);
  for (Split s : kAllSplits) {
    for (std::size_t e = 0; e < d.split(s).size(); ++e) {
      EXPECT_EQ(back.split(s)[e].u, d.split(s)[e].u) << ToString(s) << " " << e;
      EXPECT_EQ(back.split(s)[e].y, d.split(s)[e].y) << ToString(s) << " " << e;
      EXPECT_EQ(back.split(s)[e].y_clean, d.split(s)[e].y_clean) << ToString(s) << " " << e;
    }
  }
  EXPECT_EQ(back.normalization.u_max, d.normalization.u_max);
  EXPECT_EQ(back.normalization.y_min, d.normalization.y_min);
  // Without names for two channels, the single names are numbered.
  const Dataset unnamed = LoadMatDataset(path, {});
  EXPECT_EQ(unnamed.input_names, (std::vector<std::string>{"u1", "u2"}));
  EXPECT_EQ(unnamed.output_names, (std::vector<std::string>{"y1", "y2"}));
}

// A file whose splits disagree on the channels, or whose range does not have one value per channel,
// is refused with the variable and what it must be.
TEST(DatasetMat, RefusesChannelsThatDisagree) {
  const std::string dir = test::TempDir("dataset-mat-mimo-bad");
  const Eigen::MatrixXd one = Eigen::VectorXd::LinSpaced(4, 1.5, 3.7);
  const MatMatrix two("U_val", {4, 1, 2}, std::vector<double>{1.5, 2, 2.5, 3, 3.7, 3, 2, 1.5});
  auto error_of = [](const std::string& path) {
    try {
      LoadMatDataset(path, {});
    } catch (const InputError& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  WriteMatV5(dir + "/splits.mat",
             {{"U_train", one}, {"Y_train", one}, two, {"Y_val", one}, {"U_test", one}, {"Y_test", one}});
  EXPECT_TRUE(test::Contains(error_of(dir + "/splits.mat"),
                             "the validation split has 2 input(s) and 1 output(s), the training split 1 and 1"));
  WriteMatV5(dir + "/range.mat", {{"U_train", one},
                                  {"Y_train", one},
                                  {"U_val", one},
                                  {"Y_val", one},
                                  {"U_test", one},
                                  {"Y_test", one},
                                  {"U_min", Eigen::MatrixXd::Constant(1, 2, 1.5)},
                                  {"U_max", Eigen::MatrixXd::Constant(1, 2, 3.7)}});
  EXPECT_TRUE(test::Contains(error_of(dir + "/range.mat"),
                             "variable 'U_min' must hold one value per channel (1: a scalar; it is 1×2)"));
  EXPECT_THROW(MatMatrix("x", {2, 2}, {1.0, 2.0}), std::invalid_argument);  // values that do not fill it
}

}  // namespace
}  // namespace issmpc::internal
