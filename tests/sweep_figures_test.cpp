// A sweep's figures (framework/src/run/sweep_figures.h): where each group goes (the first grouping
// key along x, a panel per value of the others), the labels they are shown with, the figure settings
// of the shard record, and a figure that cannot be drawn as a note, never a failed merge.
#include "sweep_figures.h"

#include <filesystem>
#include <string>

#include <gtest/gtest.h>

#include "issmpc/files.h"
#include "test_util.h"

namespace issmpc::internal {
namespace {
namespace fs = std::filesystem;

bool Contains(const std::string& s, const std::string& part) { return s.find(part) != std::string::npos; }

/// Two grouping keys, four groups in the order the cases met them: (lstm, a), (lstm, b), (gru, a),
/// (gru, b); the labels are the short ones SweepValueLabels gives.
struct TwoKeys {
  Aggregate groups;
  SweepFigureData data;
  TwoKeys() {
    groups.group_keys = {"identification.model", "dataset.file"};
    data.group_values = {{"lstm", "gru"}, {"data/a.mat", "data/b.mat"}};
    data.group_labels = {{"lstm", "gru"}, {"a.mat", "b.mat"}};
    for (const char* model : {"lstm", "gru"}) {
      for (const char* file : {"data/a.mat", "data/b.mat"}) groups.Find({model, file});
    }
    data.pairs = {"ekf/ipopt", "ekf/nlopt"};
  }
};

TEST(SweepFigures, GroupsAreLabelledWithTheShortValues) {
  const TwoKeys t;
  EXPECT_EQ(GroupLabel(t.groups, t.data, 1, 0, true), "identification.model = lstm; dataset.file = b.mat");
  EXPECT_EQ(GroupLabel(t.groups, t.data, 2, 0, false), "gru, a.mat");
  EXPECT_EQ(GroupLabel(t.groups, t.data, 3, 1, true), "dataset.file = b.mat");
  EXPECT_EQ(GroupLabel(t.groups, t.data, 3, 2, true), "all");  // no key from there on
}

TEST(SweepFigures, IaeHasTheFirstKeyAlongXAndAPanelPerValueOfTheOthers) {
  const TwoKeys t;
  Figure f;
  const IaeLayout l = LayOutIae(t.groups, t.data, &f);
  EXPECT_EQ(l.slot, (std::vector<int>{0, 0, 1, 1}));      // lstm, lstm, gru, gru
  EXPECT_EQ(l.panel_of, (std::vector<int>{0, 1, 0, 1}));  // a, b, a, b
  EXPECT_EQ(l.panel_titles, (std::vector<std::string>{"dataset.file = a.mat", "dataset.file = b.mat"}));
  ASSERT_EQ(f.xtics.size(), 2u);
  EXPECT_EQ(f.xtics[0], (std::pair<double, std::string>{0.0, "lstm"}));
  EXPECT_EQ(f.xtics[1], (std::pair<double, std::string>{1.0, "gru"}));
  // One grouping key: a slot per group, one untitled panel.
  Aggregate one;
  one.group_keys = {"mpc.horizon_steps"};
  one.Find({"3"});
  one.Find({"5"});
  SweepFigureData data;
  data.group_values = {{"3", "5"}};
  data.group_labels = {{"3", "5"}};
  Figure g;
  const IaeLayout m = LayOutIae(one, data, &g);
  EXPECT_EQ(m.slot, (std::vector<int>{0, 1}));
  EXPECT_EQ(m.panel_titles, (std::vector<std::string>{""}));
  EXPECT_EQ(g.xtics[1], (std::pair<double, std::string>{1.0, "5"}));
}

TEST(SweepFigures, SettingsComeFromTheShardRecord) {
  EXPECT_TRUE(FiguresOf(nlohmann::json::object()).enabled);  // an older record: PNG
  EXPECT_EQ(FiguresOf(nlohmann::json::object()).formats, (std::vector<std::string>{"png"}));
  const nlohmann::json svg = {{"figures", {{"enabled", true}, {"formats", {"svg", "pdf"}}}}};
  EXPECT_EQ(FiguresOf(svg).formats, (std::vector<std::string>{"svg", "pdf"}));
  EXPECT_FALSE(FiguresOf({{"figures", {{"enabled", false}}}}).enabled);
}

TEST(SweepFigures, DrawsBothFiguresOrSaysWhyNot) {
  TwoKeys t;
  for (int g = 0; g < 4; ++g) {
    t.data.solve_times[{g, "ekf/ipopt"}] = {0.01 * (g + 1), 0.02 * (g + 1)};
    t.data.iae_points["ekf/ipopt"].emplace_back(g, 100.0 + g);
  }
  const nlohmann::json first = {{"scenario", "figs"}};
  const std::string dir = test::TempDir("sweep-figures");
  EXPECT_EQ(DrawSweepFigures(t.groups, t.data, first, dir), "");
  const std::string cdf = ReadFile(dir + "/figures/solve_time_cdf.gp");
  EXPECT_TRUE(Contains(cdf, "set multiplot layout 4,1")) << cdf;  // a panel per group
  EXPECT_TRUE(Contains(cdf, "set title \"identification.model = gru; dataset.file = a.mat\"")) << cdf;
  const std::string iae = ReadFile(dir + "/figures/iae.gp");
  EXPECT_TRUE(Contains(iae, "set multiplot layout 2,1")) << iae;  // a panel per data set
  EXPECT_TRUE(fs::exists(dir + "/figures/iae.png"));
  // Figures off: nothing is written.
  const std::string off = test::TempDir("sweep-figures-off");
  EXPECT_EQ(DrawSweepFigures(t.groups, t.data, {{"scenario", "figs"}, {"figures", {{"enabled", false}}}}, off), "");
  EXPECT_FALSE(fs::exists(off + "/figures"));
  // A folder that cannot be made (a file is in the way): a note, not an exception.
  WriteFileAtomic(off + "/figures", "in the way\n");
  const std::string note = DrawSweepFigures(t.groups, t.data, first, off);
  EXPECT_EQ(note.rfind(" (figures not drawn: ", 0), 0u) << note;
}

// The estimate's error over time: a panel per group that has one, a curve per pair on a log axis
// (an exact estimate, e = 0, drawn at 1e-6) and the group's band dashed.
TEST(SweepFigures, EstimationErrorIsAPanelPerGroupOnALogAxis) {
  TwoKeys t;
  const Eigen::Vector3d time(0, 10, 20);
  t.data.estimation_error[{0, "ekf/ipopt"}] = {time, Eigen::Vector3d(0.5, 0.02, 0.0)};
  t.data.estimation_error[{0, "ekf/nlopt"}] = {time, Eigen::Vector3d(0.4, 0.03, 0.01)};
  t.data.estimation_error[{3, "ekf/ipopt"}] = {time, Eigen::Vector3d(1.0, 0.1, 0.05)};
  t.data.estimation_band[0] = 0.05;
  const std::string dir = test::TempDir("sweep-figures-estimation");
  EXPECT_EQ(DrawSweepFigures(t.groups, t.data, {{"scenario", "figs"}}, dir), "");
  const std::string gp = ReadFile(dir + "/figures/estimation_error.gp");
  EXPECT_TRUE(Contains(gp, "set logscale y")) << gp;
  EXPECT_TRUE(Contains(gp, "set multiplot layout 2,1")) << gp;  // groups 0 and 3 only
  EXPECT_TRUE(Contains(gp, "set title \"identification.model = gru; dataset.file = b.mat\"")) << gp;
  const std::string dat = ReadFile(dir + "/figures/estimation_error.dat");
  EXPECT_TRUE(Contains(dat, "# ekf/ipopt\n0 0.5\n10 0.02\n20 1e-06\n")) << dat;
  EXPECT_TRUE(Contains(dat, "# estimation band\n0 0.05\n10 0.05\n20 0.05\n")) << dat;
  EXPECT_TRUE(fs::exists(dir + "/figures/estimation_error.png"));
}

}  // namespace
}  // namespace issmpc::internal
