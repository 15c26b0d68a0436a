// The CSV data set format (framework/src/data/dataset_csv.cpp; the format is described in dataset.h):
// the exact text the writer produces, round trips that keep every bit, what the reader lets a file
// omit or reorder, and the refusals of both, with their messages (docs/errors.md).
#include <gtest/gtest.h>

#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <sstream>
#include <string>
#include <vector>

#include "dataset_formats.h"
#include "issmpc/error.h"
#include "issmpc/rng.h"
#include "test_util.h"

namespace issmpc::internal {
namespace {

std::string Slurp(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

void Spill(const std::string& path, const std::string& text) { std::ofstream(path, std::ios::binary) << text; }

Experiment Samples(std::vector<double> u, std::vector<double> y, std::vector<double> clean = {}) {
  Experiment e;
  e.u = Eigen::Map<Eigen::VectorXd>(u.data(), static_cast<Eigen::Index>(u.size()));
  e.y = Eigen::Map<Eigen::VectorXd>(y.data(), static_cast<Eigen::Index>(y.size()));
  if (!clean.empty()) e.y_clean = Eigen::Map<Eigen::VectorXd>(clean.data(), static_cast<Eigen::Index>(clean.size()));
  return e;
}

bool SameBits(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b) {
  return a.rows() == b.rows() && a.cols() == b.cols() &&
         std::memcmp(a.data(), b.data(), static_cast<size_t>(a.size()) * sizeof(double)) == 0;
}

class DatasetCsvFormat : public ::testing::Test {
 protected:
  void SetUp() override { path_ = test::TempDir("dataset-csv") + "/d.csv"; }
  // The reader's message for a file of line 1 `first`, then `rest`; "(read)" when it reads the file.
  std::string ReadError(const std::string& rest,
                        const std::string& first = "# issmpc dataset v1 inputs=q3 outputs=pH sample_time_s=10") {
    Spill(path_, first + "\n" + rest);
    try {
      LoadCsvDataset(path_, {});
    } catch (const InputError& e) {
      return e.what();
    }
    return "(read)";
  }
  // The writer's message for `d`; "(written)" when it writes the file.
  std::string WriteError(const Dataset& d) {
    try {
      SaveCsvDataset(d, path_);
    } catch (const InputError& e) {
      return e.what();
    }
    return "(written)";
  }
  std::string path_;
};

// The writer's text is the layout dataset.h documents: line 1 with the names and the metadata, the
// header, a row per sample with t_s = k · sample_time_s, _clean fields empty where unknown, numbers in
// their shortest round-trip form.
TEST_F(DatasetCsvFormat, WritesTheDocumentedLayout) {
  Dataset d;
  d.sample_time_s = 10;
  d.input_names = {"q3"};
  d.output_names = {"pH"};
  d.train = {Samples({15.5, 12.5}, {7.25, 7}, {7.2, 7.1})};
  d.validation = {Samples({13}, {6.5})};
  d.test = {Samples({14}, {0.1})};
  d.normalization.u_min = Eigen::VectorXd::Constant(1, 12.5);
  d.normalization.u_max = Eigen::VectorXd::Constant(1, 17);
  d.normalization.y_min = Eigen::VectorXd::Constant(1, 6);
  d.normalization.y_max = Eigen::VectorXd::Constant(1, 8);
  SaveCsvDataset(d, path_);
  EXPECT_EQ(Slurp(path_),
            "# issmpc dataset v1 inputs=q3 outputs=pH sample_time_s=10 u_min=12.5 u_max=17 y_min=6 y_max=8\n"
            "split,experiment,k,t_s,q3,pH,pH_clean\n"
            "train,0,0,0,15.5,7.25,7.2\n"
            "train,0,1,10,12.5,7,7.1\n"
            "validation,0,0,0,13,6.5,\n"
            "test,0,0,0,14,0.1,\n");
  // A range with max = min cannot normalise: left out, so the reader fits it from the data.
  d.normalization.y_max = d.normalization.y_min;
  SaveCsvDataset(d, path_);
  EXPECT_EQ(Slurp(path_).substr(0, Slurp(path_).find('\n')),
            "# issmpc dataset v1 inputs=q3 outputs=pH sample_time_s=10 u_min=12.5 u_max=17");
}

TEST_F(DatasetCsvFormat, ARoundTripKeepsEveryBit) {
  Rng rng(24);
  Dataset d;
  d.sample_time_s = 0.1;
  d.input_names = {"q1", "q3"};
  d.output_names = {"pH", "h_m"};
  for (std::vector<Experiment>* split : {&d.train, &d.validation, &d.test}) {
    for (int e = 0; e < 2; ++e) {
      Experiment x;
      x.u = Eigen::MatrixXd::NullaryExpr(7 + e, 2, [&] { return rng.Normal(14.0, 3.0); });
      x.y = Eigen::MatrixXd::NullaryExpr(7 + e, 2, [&] { return rng.Normal(7.0, 1.0) * 1e-7; });
      if (e == 0) x.y_clean = x.y / 3.0;
      split->push_back(x);
    }
  }
  d.train[1].u(0, 0) = std::numeric_limits<double>::denorm_min();
  d.train[1].u(1, 0) = std::numeric_limits<double>::max();
  d.train[1].u(2, 0) = -0.0;
  d.train[1].u(3, 0) = 1.0 / 3.0;
  d.FitNormalization(Eigen::Vector2d(1, 12.5), Eigen::Vector2d(3, 17));
  SaveCsvDataset(d, path_);
  const Dataset back = LoadCsvDataset(path_, {});
  EXPECT_EQ(back.sample_time_s, 0.1);
  EXPECT_EQ(back.input_names, d.input_names);
  EXPECT_EQ(back.output_names, d.output_names);
  for (Split s : kAllSplits) {
    ASSERT_EQ(back.split(s).size(), 2u);
    for (int e = 0; e < 2; ++e) {
      SCOPED_TRACE(std::string(ToString(s)) + " experiment " + std::to_string(e));
      EXPECT_TRUE(SameBits(back.split(s)[e].u, d.split(s)[e].u));
      EXPECT_TRUE(SameBits(back.split(s)[e].y, d.split(s)[e].y));
      EXPECT_EQ(back.split(s)[e].has_clean_output(), e == 0);
      if (e == 0) EXPECT_TRUE(SameBits(back.split(s)[e].y_clean, d.split(s)[e].y_clean));
    }
  }
  EXPECT_TRUE(SameBits(back.normalization.y_min, d.normalization.y_min));
  EXPECT_TRUE(SameBits(back.normalization.y_max, d.normalization.y_max));
}

// Columns in any order after the fixed four, spaces around fields, a '+' sign, CRLF endings, blank and
// '#' lines; without sample_time_s and ranges the options' sample time and the training split's ranges.
TEST_F(DatasetCsvFormat, ReadsWhatTheFormatLetsAFileReorderOrOmit) {
  Spill(path_,
        "# issmpc dataset v1 inputs=q1,q3 outputs=pH\r\n"
        "split,experiment,k,t_s,pH,q3,q1\r\n"
        "# a comment\r\n"
        "train,0,0,0, 7.5 ,+13,1\r\n"
        "\r\n"
        "train,0,1,2.5,6.5,16,2\r\n"
        "validation,0,0,0,7,14,3\n"
        "test,0,0,0,7.2,15,4");
  const Dataset d = LoadCsvDataset(path_, {2.5});  // DatasetImportOptions::sample_time_s
  EXPECT_EQ(d.sample_time_s, 2.5);
  EXPECT_EQ(d.input_names, (std::vector<std::string>{"q1", "q3"}));
  ASSERT_EQ(d.train.size(), 1u);
  EXPECT_EQ(d.train[0].u, (Eigen::MatrixXd(2, 2) << 1, 13, 2, 16).finished());  // channel order of line 1
  EXPECT_EQ(d.train[0].y, (Eigen::MatrixXd(2, 1) << 7.5, 6.5).finished());
  EXPECT_EQ(d.test[0].u, (Eigen::MatrixXd(1, 2) << 4, 15).finished());
  EXPECT_EQ(d.normalization.u_min, Eigen::Vector2d(1, 13));  // the training input's range
  EXPECT_EQ(d.normalization.u_max, Eigen::Vector2d(2, 16));
  EXPECT_EQ(d.normalization.y_min, Eigen::VectorXd::Constant(1, 6.5));  // fitted on the training output
  EXPECT_EQ(d.normalization.y_max, Eigen::VectorXd::Constant(1, 7.5));
}

TEST_F(DatasetCsvFormat, RefusesWithTheLineAndWhatIsWrong) {
  const std::string h = "split,experiment,k,t_s,q3,pH\n", hc = "split,experiment,k,t_s,q3,pH,pH_clean\n";
  struct Case {
    std::string rest, first, message;
  };
  const std::string line1 = "# issmpc dataset v1 inputs=q3 outputs=pH sample_time_s=10";
  const std::vector<Case> cases = {
      {h, "# issmpc dataset v1 inputs=q3 inputs=q4 outputs=pH", ":1: key 'inputs' given twice"},
      {h, "# issmpc dataset v1 inputs=q3 outputs=pH sample_time_s", ":1: 'sample_time_s' is not key=value"},
      {h, "# issmpc dataset v1 inputs=q\"3 outputs=pH", ":1: inputs=q\"3: 'q\"3' is not a valid name"},
      {"split,experiment,k,t_s,pH\n", "# issmpc dataset v1 inputs=pH outputs=pH",
       ":1: input and output names must be distinct (inputs=pH outputs=pH)"},
      {"split,experiment,k,t_s,q1,q3,pH,h,pH_clean\n", "# issmpc dataset v1 inputs=q1,q3 outputs=pH,h",
       ":2: missing column 'h_clean' (give a _clean column for every output or for none)"},
      {h + "validation,1,0,0,13,6.5\n", line1,
       ":3: validation experiment 1 follows no earlier validation experiment (the experiments of a split must be "
       "numbered 0, 1, 2, ... in file order)"},
      {hc + "train,0,0,0,13,6.5,6.4\ntrain,0,1,10,13,6.5,\n", line1,
       ":4: the _clean columns are empty but given on line 3 of train experiment 0 (give them on every row of an "
       "experiment or on none)"},
      {"split,experiment,k,t_s,q1,q3,pH,h,pH_clean,h_clean\ntrain,0,0,0,1,2,3,4,5,\n",
       "# issmpc dataset v1 inputs=q1,q3 outputs=pH,h",
       ":3: the _clean columns must all be given or all be empty on a row"},
      {h + "train,0,0,0,13,6.5\ntrain,0,1,10,13,6.5,\n", line1, ":4: 7 fields but the header (line 2) has 6 columns"},
      {h + "train,0,0,0,13,6.5\ntrain,0,1,ten,13,6.5\n", line1, ":4: column 't_s': 'ten' is not a number"},
  };
  for (const Case& c : cases) {
    SCOPED_TRACE(c.first + "\n" + c.rest);
    EXPECT_EQ(ReadError(c.rest, c.first), path_ + c.message);
  }
}

TEST_F(DatasetCsvFormat, TheWriterRefusesNamesTheHeaderCannotHoldAndWritesNothing) {
  Dataset d;
  d.train = d.validation = d.test = {Samples({13, 14}, {7, 7.5})};
  d.input_names = {"q 3"};
  EXPECT_EQ(WriteError(d), path_ +
                               ": cannot write the variable name 'q 3' to CSV (names must be non-empty, without "
                               "spaces, commas, '=', '#' or quotes)");
  d.input_names = {"k"};
  EXPECT_EQ(WriteError(d), path_ +
                               ": the CSV column name 'k' would appear twice (input and output names must be distinct "
                               "and differ from split, experiment, k, t_s)");
  EXPECT_FALSE(std::filesystem::exists(path_));
}

}  // namespace
}  // namespace issmpc::internal
