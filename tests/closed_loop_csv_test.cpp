// The closed-loop CSV (framework/src/stages/closed_loop_csv.h): the columns docs/scenario-format.md
// lists, in its order; what the writer writes the reader reads back, column for column and to the
// last bit; a file that is not that layout (a column missing, added, repeated, a row too long, a
// field that is not a number) is refused with the file, the line and what is wrong.
#include "closed_loop_csv.h"

#include <cmath>
#include <filesystem>
#include <limits>
#include <stdexcept>
#include <string>

#include <gtest/gtest.h>

#include "issmpc/error.h"
#include "issmpc/files.h"
#include "test_util.h"

namespace issmpc::internal {
namespace {

const double kNaN = std::numeric_limits<double>::quiet_NaN();

/// A 4-sample trace whose every column holds values of its own (no two columns alike), with one
/// disturbed parameter, the offset-free columns, a sample without a solve, and a plant that failed
/// during the last sample.
ClosedLoopTrace DistinctTrace() {
  const int n = 4;
  ClosedLoopTrace tr;
  tr.samples_completed = n;
  tr.time_s = Eigen::VectorXd::LinSpaced(n, 0.0, 30.0);  // Ts = 10 s
  auto col = [&](double base) {
    Eigen::MatrixXd m(n, 1);
    for (int k = 0; k < n; ++k) m(k, 0) = base + 0.1 * k;
    return m;
  };
  tr.setpoint = col(7.0);
  tr.setpoint(0, 0) = kNaN;  // the controller is off at k = 0
  tr.u = col(15.6);
  tr.y = col(7.02);
  tr.y_measured = col(7.03);
  tr.y_hat = col(7.04);
  tr.solve_time_s = Eigen::VectorXd(n);
  tr.solve_time_s << kNaN, 0.1 + 0.2, 1e-3, 2.5e-3;  // 0.1 + 0.2: not a short decimal, must come back exactly
  tr.observer_time_s = Eigen::VectorXd(n);
  tr.observer_time_s << 4e-6, 0.1 + 0.7, 5.5e-6, kNaN;  // NaN: a sample not timed
  tr.iterations = Eigen::VectorXi(n);
  tr.iterations << 0, 11, 12, 13;
  tr.status = {MpcSolveStatus::kSolved, MpcSolveStatus::kAcceptable, MpcSolveStatus::kIterationLimit,
               MpcSolveStatus::kFailed};
  tr.fallback = {0, 0, 1, 1};
  tr.observer_failed = {0, 1, 0, 0};
  tr.parameter_names = {"q2_mL_s"};
  tr.parameters = col(0.55);
  tr.disturbance_estimate = col(-0.2);
  tr.target_clamped = {0, 0, 0, 1};
  tr.plant_result.status = PlantStatus::kIntegratorFailure;
  return tr;
}

std::string Csv(const std::string& dir, const std::string& name, const std::string& text) {
  std::string path = dir + "/" + name;
  WriteFileAtomic(path, text);
  return path;
}

std::string ErrorOf(const std::string& path) {
  try {
    ReadClosedLoopCsv(path);
  } catch (const InputError& e) {
    return e.what();
  }
  return "";
}

void ExpectSameColumn(const ClosedLoopCsv& csv, const std::string& name, const Eigen::VectorXd& expected) {
  const Eigen::VectorXd got = csv.Column(name);
  ASSERT_EQ(got.size(), expected.size()) << name;
  for (Eigen::Index k = 0; k < got.size(); ++k) {
    if (std::isnan(expected[k])) {
      EXPECT_TRUE(std::isnan(got[k])) << name << " row " << k;
    } else {
      EXPECT_EQ(got[k], expected[k]) << name << " row " << k;  // bit for bit: %.17g round-trips
    }
  }
}

template <typename T>
Eigen::VectorXd AsVector(const std::vector<T>& v) {
  Eigen::VectorXd out(static_cast<Eigen::Index>(v.size()));
  for (std::size_t i = 0; i < v.size(); ++i) out[static_cast<Eigen::Index>(i)] = static_cast<double>(v[i]);
  return out;
}

// The header of docs/scenario-format.md ("closed_loop/<observer>+<solver>.csv"), names of ph_reactor.
const char* kHeader =
    "time_s,setpoint_pH,q3,pH,pH_measured,pH_hat,solve_time_s,observer_time_s,iterations,solve_status,fallback,"
    "observer_failed,plant_failed,q2_mL_s,d_hat_pH,target_clamped";

TEST(ClosedLoopCsv, ReadsBackWhatTheWriterWroteColumnForColumn) {
  const std::string dir = test::TempDir("closed-loop-csv");
  const ClosedLoopTrace tr = DistinctTrace();
  const std::string path = dir + "/" + ClosedLoopCsvName("ekf", "ipopt").substr(12);
  WriteClosedLoopCsv(path, tr, {"q3"}, {"pH"}, true);
  const std::string text = ReadFile(path);
  EXPECT_EQ(text.substr(0, text.find('\n')), kHeader);

  const ClosedLoopCsv csv = ReadClosedLoopCsv(path);
  EXPECT_EQ(csv.layout.input_names, std::vector<std::string>{"q3"});
  EXPECT_EQ(csv.layout.output_names, std::vector<std::string>{"pH"});
  EXPECT_EQ(csv.layout.parameter_names, tr.parameter_names);
  EXPECT_TRUE(csv.layout.offset_free);
  ASSERT_EQ(csv.data.rows(), 4);
  ASSERT_EQ(csv.data.cols(), 16);
  ExpectSameColumn(csv, "time_s", tr.time_s);
  ExpectSameColumn(csv, "setpoint_pH", tr.setpoint.col(0));
  ExpectSameColumn(csv, "q3", tr.u.col(0));
  ExpectSameColumn(csv, "pH", tr.y.col(0));
  ExpectSameColumn(csv, "pH_measured", tr.y_measured.col(0));
  ExpectSameColumn(csv, "pH_hat", tr.y_hat.col(0));
  ExpectSameColumn(csv, "solve_time_s", tr.solve_time_s);
  ExpectSameColumn(csv, "observer_time_s", tr.observer_time_s);
  ExpectSameColumn(csv, "iterations", tr.iterations.cast<double>());
  // −1 where no solve ran (NaN solve time), else the MpcSolveStatus value.
  ExpectSameColumn(csv, "solve_status", (Eigen::VectorXd(4) << -1, 1, 2, 6).finished());
  ExpectSameColumn(csv, "fallback", AsVector(tr.fallback));
  ExpectSameColumn(csv, "observer_failed", AsVector(tr.observer_failed));
  ExpectSameColumn(csv, "plant_failed", (Eigen::VectorXd(4) << 0, 0, 0, 1).finished());  // the last row only
  ExpectSameColumn(csv, "q2_mL_s", tr.parameters.col(0));
  ExpectSameColumn(csv, "d_hat_pH", tr.disturbance_estimate.col(0));
  ExpectSameColumn(csv, "target_clamped", AsVector(tr.target_clamped));
  try {
    csv.Column("solve_time");
    ADD_FAILURE() << "a column that is not there was found";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("no column 'solve_time' (columns: time_s, setpoint_pH"), std::string::npos)
        << e.what();
  }
}

TEST(ClosedLoopCsv, TheLayoutFollowsTheRun) {
  const std::string dir = test::TempDir("closed-loop-csv-layouts");
  EXPECT_EQ(ClosedLoopCsvName("lstm_observer", "ipopt"), "closed_loop/lstm_observer+ipopt.csv");
  // No disturbances, no offset-free MPC: the paper's thirteen columns; a complete run: plant_failed 0.
  ClosedLoopTrace tr = DistinctTrace();
  tr.parameter_names.clear();
  tr.parameters.resize(4, 0);
  tr.plant_result.status = PlantStatus::kOk;
  const std::string path = dir + "/plain.csv";
  WriteClosedLoopCsv(path, tr, {"u"}, {"y"}, false);
  const ClosedLoopCsv csv = ReadClosedLoopCsv(path);
  EXPECT_EQ(csv.layout.Columns(),
            (std::vector<std::string>{"time_s", "setpoint_y", "u", "y", "y_measured", "y_hat", "solve_time_s",
                                      "observer_time_s", "iterations", "solve_status", "fallback", "observer_failed",
                                      "plant_failed"}));
  EXPECT_FALSE(csv.layout.offset_free);
  ExpectSameColumn(csv, "plant_failed", Eigen::VectorXd::Zero(4));
  // A trace without observer times (hand-made): NaN in their column.
  tr.observer_time_s.resize(0);
  WriteClosedLoopCsv(path, tr, {"u"}, {"y"}, false);
  ExpectSameColumn(ReadClosedLoopCsv(path), "observer_time_s", Eigen::VectorXd::Constant(4, kNaN));
  // A plant that failed during the first sample: the header alone.
  tr.samples_completed = 0;
  tr.plant_result.status = PlantStatus::kLeftDomain;
  WriteClosedLoopCsv(path, tr, {"u"}, {"y"}, false);
  EXPECT_EQ(ReadClosedLoopCsv(path).data.rows(), 0);
}

// Two inputs and two outputs (the quadruple tank's names): a column per channel, in the plant's order,
// read back with the names and the values of each.
TEST(ClosedLoopCsv, HasAColumnPerChannel) {
  const std::string dir = test::TempDir("closed-loop-csv-mimo");
  ClosedLoopTrace tr = DistinctTrace();
  auto two = [](const Eigen::MatrixXd& m, double shift) {
    Eigen::MatrixXd out(m.rows(), 2);
    out << m, (m.array() + shift).matrix();
    return out;
  };
  tr.setpoint = two(tr.setpoint, 1.0);
  tr.u = two(tr.u, 2.0);
  tr.y = two(tr.y, 3.0);
  tr.y_measured = two(tr.y_measured, 4.0);
  tr.y_hat = two(tr.y_hat, 5.0);
  tr.disturbance_estimate = two(tr.disturbance_estimate, 6.0);
  const std::string path = dir + "/mimo.csv";
  WriteClosedLoopCsv(path, tr, {"v1", "v2"}, {"y1", "y2"}, true);
  const ClosedLoopCsv csv = ReadClosedLoopCsv(path);
  EXPECT_EQ(csv.layout.Columns(), (std::vector<std::string>{"time_s",
                                                            "setpoint_y1",
                                                            "setpoint_y2",
                                                            "v1",
                                                            "v2",
                                                            "y1",
                                                            "y2",
                                                            "y1_measured",
                                                            "y2_measured",
                                                            "y1_hat",
                                                            "y2_hat",
                                                            "solve_time_s",
                                                            "observer_time_s",
                                                            "iterations",
                                                            "solve_status",
                                                            "fallback",
                                                            "observer_failed",
                                                            "plant_failed",
                                                            "q2_mL_s",
                                                            "d_hat_y1",
                                                            "d_hat_y2",
                                                            "target_clamped"}));
  EXPECT_TRUE(csv.layout.offset_free);
  for (int j = 0; j < 2; ++j) {
    const std::string y = "y" + std::to_string(j + 1);
    ExpectSameColumn(csv, "setpoint_" + y, tr.setpoint.col(j));
    ExpectSameColumn(csv, "v" + std::to_string(j + 1), tr.u.col(j));
    ExpectSameColumn(csv, y, tr.y.col(j));
    ExpectSameColumn(csv, y + "_measured", tr.y_measured.col(j));
    ExpectSameColumn(csv, y + "_hat", tr.y_hat.col(j));
    ExpectSameColumn(csv, "d_hat_" + y, tr.disturbance_estimate.col(j));
  }
  ExpectSameColumn(csv, "target_clamped", AsVector(tr.target_clamped));
  // Names that do not match the trace's channels are a programming error, not a file.
  EXPECT_THROW(WriteClosedLoopCsv(path, tr, {"v1"}, {"y1", "y2"}, false), std::invalid_argument);
}

TEST(ClosedLoopCsv, RefusesAFileThatIsNotTheLayout) {
  const std::string dir = test::TempDir("closed-loop-csv-bad");
  const std::string row = "0,nan,15.6,7,7,7,nan,4e-06,0,-1,0,0,0,0.55,0,0\n";
  const std::string header = std::string(kHeader) + "\n";
  struct Bad {
    std::string name, text, needle;
  };
  const std::vector<Bad> bad = {
      {"missing.csv", "time_s,setpoint_pH,q3,pH,pH_measured,pH_hat,iterations\n",
       "missing.csv: not a closed-loop CSV: column 7 is 'iterations' where 'solve_time_s' belongs"},
      {"short.csv", "time_s,setpoint_pH,q3,pH,pH_measured,pH_hat\n",
       "short.csv: not a closed-loop CSV: column 'solve_time_s' is missing (the header ends after 6 columns)"},
      {"extra.csv", "time_s,setpoint_pH,q3,pH,pH_measured,pH_hat,cost,solve_time_s\n",
       "column 7 is 'cost' where 'solve_time_s' belongs"},
      {"renamed.csv", "time_s,setpoint_pH,q3,y,pH_measured,pH_hat\n", "column 4 is 'y' where 'pH' belongs"},
      {"twice.csv", header.substr(0, header.size() - 1) + ",time_s\n" + row,
       "twice.csv: not a closed-loop CSV: column 'time_s' appears twice"},
      {"long_row.csv", header + row + "0,nan,15.6,7,7,7,nan,4e-06,0,-1,0,0,0,0.55,0,0,9\n",
       "long_row.csv:3: 17 fields, the header has 16 columns"},
      {"short_row.csv", header + "0,nan,15.6\n", "short_row.csv:2: 3 fields, the header has 16 columns"},
      {"text.csv", header + "0,nan,15.6,7,7,7,fast,4e-06,0,-1,0,0,0,0.55,0,0\n",
       "text.csv:2: column 'solve_time_s': 'fast' is not a number"},
      {"empty.csv", "", "empty.csv: empty file"},
  };
  for (const Bad& b : bad) {
    const std::string e = ErrorOf(Csv(dir, b.name, b.text));
    EXPECT_NE(e.find(b.needle), std::string::npos) << b.name << ": '" << b.needle << "' not in: " << e;
  }
  // The message lists what is allowed.
  EXPECT_NE(ErrorOf(dir + "/missing.csv").find("(allowed: time_s, setpoint_<y>, <u>, <y>, <y>_measured"),
            std::string::npos);
  EXPECT_NE(ErrorOf(dir + "/absent.csv").find("cannot read"), std::string::npos);
  EXPECT_TRUE(ErrorOf(Csv(dir, "good.csv", header + row)).empty());  // the same rows, well formed
}

}  // namespace
}  // namespace issmpc::internal
