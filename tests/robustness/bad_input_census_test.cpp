// The bad-input census: every row is one wrong input a user can give `issmpc run` — a
// malformed or misspelt scenario, a value out of range, an unknown plugin or plugin option, a missing,
// empty, truncated or corrupt data or model file, a model that is not δISS, a set-point the model cannot
// reach, an input that empties the pH reactor's tank — run through the real command line. Each must
//   1. end with exit status 2 (bad input, cli/main.cpp), never a crash, 0 or 1;
//   2. print exactly one line on stderr, "issmpc: error: <message>" (valid UTF-8, no control characters,
//      even for a binary file), with the row's fragment in it; the
//      fragment is a stable part of the message, and docs/errors.md must list it (so the doc cannot drift);
//   3. be LOCATED: the message starts (after "issmpc: error: ") with the origin of the bad value, the
//      row's `where` — "<scenario>:<line>:<col>" when the value is in the scenario file,
//      "--set <key>=<value>" when it came from the command line, "<scenario>" alone for a problem of
//      the whole file or of a key left at its default, "sweep case <id>" for a sweep case, the option
//      ("--run-id") for a command-line option — and it names `what`: the scenario key path in quotes
//      ('plant.sample_time_s'), and for a data or model file that file's name as well;
//   4. write nothing: <row>/results does not exist or is empty afterwards (validation comes before the
//      run folder, framework/src/runner.cpp).
// Rows with a non-empty `known_issue` are inputs that are not handled yet and whose fix lies outside
// this test's files; they are run, printed and counted as unhandled, and must only not crash.
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <iostream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <vector>

#include "issmpc/dataset.h"
#include "test_util.h"

namespace {
namespace fs = std::filesystem;
using nlohmann::json;

// ---- files the rows are made of -------------------------------------------------------------------

void WriteText(const std::string& path, const std::string& text) {
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out << text;
}
std::string ReadText(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}
std::string Fixture() { return issmpc::test::SourceDir() + "/tests/fixtures/ph_lstm_nx7.json"; }

/// A small valid data set of the pH reactor's shape (q3 -> pH): one 60-sample experiment per split.
issmpc::Dataset SmallDataset() {
  issmpc::Dataset d;
  d.sample_time_s = 10;
  d.input_names = {"q3"};
  d.output_names = {"pH"};
  for (auto* split : {&d.train, &d.validation, &d.test}) {
    issmpc::Experiment e;
    e.u.resize(60, 1);
    e.y.resize(60, 1);
    for (int k = 0; k < 60; ++k) {
      e.u(k, 0) =
          12.5 + 4.5 * ((k / 10) % 2);  // steps between the ends of q3's range (docs/paper-notes.md#ph-input-range)
      e.y(k, 0) = 6.0 + 3.0 * ((k / 10) % 2) - 0.01 * k;  // pH of the order of the reactor's 6-9
    }
    split->push_back(e);
  }
  d.FitNormalization(Eigen::VectorXd::Constant(1, 12.5), Eigen::VectorXd::Constant(1, 17.0));
  return d;
}

/// A MAT v5 file written byte by byte (uncompressed miMATRIX elements of real doubles), so a test can
/// make the files SaveDataset refuses to write: NaN samples, U and Y of different lengths, a missing
/// variable. Layout: 128-byte header ("IM" = little endian, version 0x0100), then per variable the
/// miMATRIX tag and its array flags, dimensions, name and real-part sub-elements.
struct MatVar {
  std::string name;
  int rows, cols;
  std::vector<double> data;  // column-major
};
void WriteMat5(const std::string& path, const std::vector<MatVar>& vars) {
  std::string out(128, ' ');
  const std::string text = "MATLAB 5.0 MAT-file, written by bad_input_census_test";
  out.replace(0, text.size(), text);
  for (int i = 116; i < 124; ++i) out[static_cast<std::size_t>(i)] = '\0';
  out[124] = 0x00;
  out[125] = 0x01;
  out[126] = 'I';
  out[127] = 'M';
  auto u32 = [](std::string* s, std::uint32_t v) {
    for (int i = 0; i < 4; ++i) s->push_back(static_cast<char>((v >> (8 * i)) & 0xff));
  };
  for (const MatVar& v : vars) {
    std::string e;
    u32(&e, 6);  // miUINT32 array flags
    u32(&e, 8);
    u32(&e, 6);  // mxDOUBLE_CLASS
    u32(&e, 0);
    u32(&e, 5);  // miINT32 dimensions
    u32(&e, 8);
    u32(&e, static_cast<std::uint32_t>(v.rows));
    u32(&e, static_cast<std::uint32_t>(v.cols));
    u32(&e, 1);  // miINT8 name, padded to 8 bytes
    u32(&e, static_cast<std::uint32_t>(v.name.size()));
    e += v.name;
    e.append((8 - v.name.size() % 8) % 8, '\0');
    u32(&e, 9);  // miDOUBLE real part
    u32(&e, static_cast<std::uint32_t>(8 * v.data.size()));
    for (double x : v.data) {
      char b[8];
      std::memcpy(b, &x, 8);
      e.append(b, 8);
    }
    u32(&out, 14);  // miMATRIX
    u32(&out, static_cast<std::uint32_t>(e.size()));
    out += e;
  }
  WriteText(path, out);
}
/// The variables of a valid data set in WriteMat5 form (T samples, one experiment per split).
std::vector<MatVar> MatSplits(int T) {
  std::vector<MatVar> vars;
  for (const char* s : {"train", "val", "test"}) {
    MatVar u{std::string("U_") + s, T, 1, {}}, y{std::string("Y_") + s, T, 1, {}};
    for (int k = 0; k < T; ++k) {
      u.data.push_back(12.5 + 4.5 * ((k / 10) % 2));
      y.data.push_back(6.0 + 3.0 * ((k / 10) % 2));
    }
    vars.push_back(u);
    vars.push_back(y);
  }
  return vars;
}

json FixtureJson() { return json::parse(ReadText(Fixture())); }
void WriteJson(const std::string& path, const json& j) { WriteText(path, j.dump(1)); }

// ---- the scenarios ----------------------------------------------------------------------------------

// Every scenario is kept small so that a row which is (wrongly) accepted would still end quickly; the
// rows themselves must stop at validation, before any work.
const char* kDatasetScenario =
    "name: census\n"
    "stages: [dataset]\n"
    "plant:\n"
    "  name: ph_reactor\n"
    "dataset:\n"
    "  train_experiments: 1\n"
    "  validation_experiments: 1\n"
    "  test_experiments: 1\n"
    "  samples_per_experiment: 100\n";

/// A loaded data file (line 6 col 9 is the value of dataset.file) and the fixture model.
std::string FileScenario(const std::string& data_file) {
  return "name: census\n"
         "stages: [dataset]\n"
         "plant:\n"
         "  name: ph_reactor\n"
         "dataset:\n"
         "  file: " +
         data_file +
         "\n"
         "  source: file\n";
}

/// The control stage on the fixture model (line 10 col 15 is the value of identification.model_file).
std::string ControlScenario(const std::string& model_file, const std::string& extra = "") {
  return "name: census\n"
         "stages: [dataset, identification, control]\n"
         "plant:\n"
         "  name: ph_reactor\n"
         "dataset:\n"
         "  train_experiments: 1\n"
         "  validation_experiments: 1\n"
         "  samples_per_experiment: 100\n"
         "identification:\n"
         "  model_file: " +
         model_file +
         "\n"
         "control:\n"
         "  pairs: [lstm_observer/ipopt]\n" +
         extra;
}
std::string FixtureControl(const std::string& extra = "") { return ControlScenario(Fixture(), extra); }

struct Row {
  std::string name;
  std::string yaml;                                     // written to <row>/s.yaml
  std::vector<std::string> args;                        // extra arguments after `run s.yaml`
  std::string fragment;                                 // a stable part of the message, listed in docs/errors.md
  std::string where;                                    // the message starts with this (its origin)
  std::string what;                                     // ... and names this (the key path, the data file)
  std::function<void(const std::string& dir)> prepare;  // writes the row's data files into <row>/
  std::string known_issue;                              // non-empty: not handled yet (printed when the test runs)
  int exit_status = 2;
  std::string detail;  // a row-specific part of the message that must appear too

  Row(std::string name_, std::string yaml_, std::vector<std::string> args_, std::string fragment_, std::string where_,
      std::string what_, std::function<void(const std::string&)> prepare_ = {})
      : name(std::move(name_)),
        yaml(std::move(yaml_)),
        args(std::move(args_)),
        fragment(std::move(fragment_)),
        where(std::move(where_)),
        what(std::move(what_)),
        prepare(std::move(prepare_)) {}
};

std::vector<Row> Rows() {
  std::vector<Row> r;
  const std::string D = kDatasetScenario;
  // ---- malformed YAML ---------------------------------------------------------------------------
  r.push_back({"yaml_bad_indentation",
               "name: x\nplant:\n  name: ph_reactor\n   sample_time_s: 10\n",
               {},
               "malformed YAML",
               "s.yaml:4:",
               "illegal map value"});
  r.push_back({"yaml_unclosed_bracket",
               "name: x\nstages: [dataset\n",
               {},
               "malformed YAML",
               "s.yaml:3:",
               "end of sequence flow not found"});
  r.push_back({"yaml_tab_indentation",
               "name: x\nplant:\n\tname: ph_reactor\n",
               {},
               "YAML indentation must use spaces",
               "s.yaml:3:",
               "line 3 is indented with a tab"});
  r.push_back({"yaml_unclosed_brace",
               "name: x\nplant: {name: ph_reactor\nseed: 1\n",
               {},
               "malformed YAML",
               "s.yaml:",
               "end of map flow not found"});
  r.push_back({"yaml_not_a_mapping",
               "- dataset\n- control\n",
               {},
               "a scenario must be a mapping of keys",
               "s.yaml:1:1",
               "got a list"});
  r.push_back({"yaml_empty_file", "", {}, "the scenario file is empty", "s.yaml", "needs at least 'name'"});
  // The scenario path itself is wrong (RunRow passes nope.yaml for this row).
  r.push_back({"scenario_missing", "", {}, "cannot read", "scenario: cannot read nope.yaml", "no such file"});
  // ---- unknown, misspelt, duplicated keys -------------------------------------------------------
  r.push_back({"key_unknown_top_level", D + "colour: blue\n", {}, "unknown key", "s.yaml:10:1", "'colour'"});
  r.push_back({"key_misspelt_top_level", D + "sed: 3\n", {}, "did you mean", "s.yaml:10:1", "'seed'"});
  r.push_back({"key_misspelt_nested",
               "name: x\nplant:\n  sample_tim_s: 10\n",
               {},
               "did you mean",
               "s.yaml:3:3",
               "'plant.sample_time_s'"});
  r.push_back(
      {"key_misspelt_section", "name: x\nplnt:\n  name: ph_reactor\n", {}, "did you mean", "s.yaml:2:1", "'plant'"});
  r.push_back({"key_misspelt_set",
               D,
               {"--set", "mpc.horizon=5"},
               "did you mean",
               "--set mpc.horizon=5",
               "'mpc.horizon_steps'"});
  r.push_back({"key_duplicated_top_level", D + "seed: 1\nseed: 2\n", {}, "duplicated key", "s.yaml:11:1", "'seed'"});
  r.push_back({"key_duplicated_nested",
               "name: x\nplant:\n  name: ph_reactor\n  name: lstm\n",
               {},
               "duplicated key",
               "s.yaml:4:3",
               "'plant.name'"});
  r.push_back(
      {"key_dotted", D + "mpc.horizon_steps: 5\n", {}, "is not a valid name", "s.yaml:10:1", "'mpc.horizon_steps'"});
  r.push_back({"set_without_value", D, {"--set", "seed"}, "expected key.path=value", "--set seed", "key.path=value"});
  // ---- wrong types ------------------------------------------------------------------------------
  r.push_back({"type_string_for_integer", D + "seed: abc\n", {}, "must be an integer", "s.yaml:10:7", "'seed'"});
  r.push_back({"type_fraction_for_integer",
               D,
               {"--set", "dataset.samples_per_experiment=2.5"},
               "must be an integer",
               "--set dataset.samples_per_experiment=2.5",
               "'dataset.samples_per_experiment'"});
  r.push_back({"type_string_for_number",
               "name: x\nplant:\n  sample_time_s: ten\n",
               {},
               "must be a finite number",
               "s.yaml:3:18",
               "'plant.sample_time_s'"});
  r.push_back({"type_list_for_scalar",
               "name: x\nplant:\n  sample_time_s: [10]\n",
               {},
               "got a list",
               "s.yaml:3:18",
               "'plant.sample_time_s'"});
  r.push_back(
      {"type_mapping_for_list", "name: x\nstages: {dataset: 1}\n", {}, "got a mapping", "s.yaml:2:", "'stages'"});
  r.push_back({"type_value_for_section",
               "name: x\nplant: ph_reactor\n",
               {},
               "must be a mapping (a section)",
               "s.yaml:2:8",
               "'plant'"});
  r.push_back({"type_bad_boolean",
               D + "control:\n  noise: maybe\n",
               {},
               "must be true or false",
               "s.yaml:11:10",
               "'control.noise'"});
  r.push_back({"type_string_in_number_list",
               D,
               {"--set", "mpc.r_diagonal=[a]"},
               "must be a list of finite numbers",
               "--set mpc.r_diagonal=[a]",
               "'mpc.r_diagonal[0]'"});
  r.push_back({"type_nan_number",
               "name: x\nplant:\n  sample_time_s: .nan\n",
               {},
               "must be a finite number",
               "s.yaml:3:18",
               "'plant.sample_time_s'"});
  r.push_back({"value_unknown_choice",
               D,
               {"--set", "stages=[dataset, identfication]"},
               "unknown value",
               "--set stages=[dataset, identfication]",
               "did you mean 'identification'"});
  // ---- out of range -----------------------------------------------------------------------------
  r.push_back({"range_negative_horizon",
               FixtureControl("mpc:\n  horizon_steps: -1\n"),
               {},
               "is out of range: must be",
               "s.yaml:14:18",
               "'mpc.horizon_steps'"});
  r.push_back({"range_zero_R",
               FixtureControl("mpc:\n  r_diagonal: [0]\n"),
               {},
               "values must be > 0",
               "s.yaml:14:15",
               "'mpc.r_diagonal'"});
  r.push_back({"range_negative_R",
               FixtureControl(),
               {"--set", "mpc.r_diagonal=[-5]"},
               "is out of range: must be",
               "--set mpc.r_diagonal=[-5]",
               "'mpc.r_diagonal[0]'"});
  r.push_back({"range_Q_not_positive_definite",
               FixtureControl("mpc:\n  q_diagonal: [0]\n"),
               {},
               "values must be > 0",
               "s.yaml:14:15",
               "'mpc.q_diagonal'"});
  r.push_back({"range_Q_negative_entry",
               FixtureControl("mpc:\n  q_diagonal: [1, 1, 1, -1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1]\n"),
               {},
               "is out of range: must be",
               "s.yaml:14:",
               "'mpc.q_diagonal[3]'"});
  r.push_back({"range_Q_wrong_length",
               FixtureControl("mpc:\n  q_diagonal: [1, 1, 1]\n"),
               {},
               "give one for all or",
               "s.yaml:14:15",
               "'mpc.q_diagonal'"});
  r.push_back({"range_zero_sample_time",
               D,
               {"--set", "plant.sample_time_s=0"},
               "is out of range: must be",
               "--set plant.sample_time_s=0",
               "'plant.sample_time_s'"});
  r.push_back({"range_empty_setpoints",
               FixtureControl("  setpoints: []\n"),
               {},
               "needs at least one set-point",
               "s.yaml:13:14",
               "'control.setpoints'"});
  r.push_back({"range_negative_hold_time",
               FixtureControl("  hold_time_s: [-10]\n"),
               {},
               "is out of range: must be",
               "s.yaml:13:",
               "'control.hold_time_s[0]'"});
  r.push_back({"range_hold_time_below_a_sample",
               FixtureControl("  hold_time_s: [5]\n"),
               {},
               "is shorter than one sample",
               "s.yaml:13:16",
               "'control.hold_time_s'"});
  r.push_back({"range_negative_seed", D + "seed: -1\n", {}, "is out of range: must be", "s.yaml:10:7", "'seed'"});
  r.push_back({"range_hold_max_below_min",
               D + "  hold_min_samples: 50\n  hold_max_samples: 40\n",
               {},
               "must be >= dataset.hold_min_samples",
               "s.yaml:11:21",
               "'dataset.hold_max_samples'"});
  r.push_back({"range_mismatch_epsilon",
               D,
               {"--set", "mismatch.epsilon=2"},
               "is out of range: must be",
               "--set mismatch.epsilon=2",
               "'mismatch.epsilon'"});
  r.push_back({"range_washout_longer_than_experiment",
               D + "identification:\n  washout_steps: 100\n",
               {"--set", "stages=[dataset, identification]"},
               "leaves no samples",
               "s.yaml:11:18",
               "'identification.washout_steps'"});
  r.push_back({"name_unsafe", "name: ../up\n", {}, "must use only letters, digits", "s.yaml:1:7", "'name'"});
  r.push_back({"stages_control_without_identification",
               D,
               {"--set", "stages=[dataset, control]"},
               "lists 'control' without 'identification'",
               "--set stages=[dataset, control]",
               "'stages'"});
  // ---- plugins: unknown names and unknown options, every category ------------------------------
  r.push_back({"plugin_unknown_plant",
               "name: x\nplant:\n  name: ph_reactr\n",
               {},
               "unknown plant plugin",
               "s.yaml:3:9",
               "did you mean 'ph_reactor'"});
  r.push_back({"plugin_unknown_trainer",
               D + "trainer:\n  name: adam\n",
               {"--set", "stages=[dataset, identification]"},
               "unknown trainer plugin",
               "s.yaml:11:9",
               "'trainer.name'"});
  r.push_back({"plugin_unknown_observer",
               FixtureControl(),
               {"--set", "control.pairs=[lstm_obsrver/ipopt]"},
               "unknown observer plugin",
               "--set control.pairs=[lstm_obsrver/ipopt]",
               "did you mean 'lstm_observer'"});
  r.push_back({"plugin_unknown_mpc_solver",
               FixtureControl(),
               {"--set", "control.pairs=[lstm_observer/ipopot]"},
               "unknown mpc_solver plugin",
               "--set control.pairs=[lstm_observer/ipopot]",
               "did you mean 'ipopt'"});
  r.push_back({"plugin_unknown_observer_section",
               FixtureControl("observers:\n  kalman: {gain: 1}\n"),
               {},
               "unknown observer plugin",
               "s.yaml:14:",
               "'observers.kalman'"});
  r.push_back({"plugin_pair_without_solver",
               FixtureControl(),
               {"--set", "control.pairs=[lstm_observer]"},
               "must be 'observer/solver'",
               "--set control.pairs=[lstm_observer]",
               "'control.pairs'"});
  r.push_back({"plugin_option_unknown_plant",
               "name: x\nplant:\n  options:\n    q3_max: 17\n",
               {},
               "unknown key",
               "s.yaml:4:5",
               "'plant.options.q3_max'"});
  r.push_back({"plugin_option_unknown_trainer",
               D + "trainer:\n  name: rmsprop\n  options:\n    learning_rat: 0.01\n",
               {"--set", "stages=[dataset, identification]"},
               "did you mean",
               "s.yaml:13:5",
               "'trainer.options.learning_rat'"});
  r.back().detail = "did you mean 'learning_rate'";
  r.push_back({"plugin_option_unknown_observer",
               FixtureControl("observers:\n  ekf:\n    process_noise: [1]\n"),
               {},
               "did you mean",
               "s.yaml:15:5",
               "'observers.ekf.process_noise'"});
  r.back().detail = "did you mean 'process_noise_variance'";
  r.push_back({"plugin_option_unknown_mpc_solver",
               FixtureControl("mpc_solvers:\n  ipopt: {max_iter: 100}\n"),
               {},
               "unknown key",
               "s.yaml:14:",
               "'mpc_solvers.ipopt.max_iter'"});
  r.push_back({"plugin_option_out_of_range",
               "name: x\nplant:\n  options:\n    n: 3\n",
               {},
               "is out of range: must be",
               "s.yaml:4:8",
               "'plant.options.n'"});
  r.push_back({"plugin_option_unknown_value",
               FixtureControl("mpc_solvers:\n  nlopt: {algorithm: LD_SLSQ}\n"),
               {},
               "unknown value",
               "s.yaml:14:",
               "did you mean 'LD_SLSQP'"});
  r.push_back({"plugin_option_cross_check",
               "name: x\nplant:\n  name: ph_reactor\n  options: {q3_max_mL_s: 12}\n",
               {},
               "must be greater than q3_min_mL_s",
               "s.yaml:3:9",
               "'plant.options'"});
  r.push_back({"plant_lstm_without_model_file",
               "name: x\nplant:\n  name: lstm\n",
               {},
               "missing required key",
               "s.yaml:3:9",
               "'plant.options.model_file'"});
  r.push_back({"plant_lstm_missing_model_file",
               "name: x\nplant:\n  name: lstm\n  options: {model_file: gone.json}\n",
               {},
               "does not exist or is not a file",
               "s.yaml:3:9",
               "gone.json"});
  // ---- an input that empties the pH reactor's tank (q1 + q2 + q3 <= C_v4 z^n, q3 <= 3.06 mL/s) ---
  r.push_back({"tank_empty_excitation",
               D + "  input_min: [1]\n",
               {},
               "empties the tank",
               "s.yaml:10:14",
               "'dataset.input_min'"});
  r.push_back({"tank_negative_flow",
               D + "  input_min: [-1]\n",
               {},
               "is negative: a flow must be >= 0",
               "s.yaml:10:14",
               "'dataset.input_min'"});
  r.push_back({"tank_empty_input_range",
               "name: x\nplant:\n  name: ph_reactor\n  options: {q3_min_mL_s: 2}\n",
               {},
               "empties the tank",
               "s.yaml:3:9",
               "q3_min_mL_s = 2 mL/s"});
  // ---- the quadruple-tank plant's option checks (docs/plants.md#quadruple-tank) --------------------
  r.push_back({"quadruple_tank_overflow_at_v_max",
               "name: x\nplant:\n  name: quadruple_tank\n  options: {v_max_V: [4, 4]}\n",
               {},
               "would rest at",
               "s.yaml:3:9",
               "lower v_max_V by the factor"});
  r.push_back({"setpoints_of_two_outputs_uneven",
               "name: x\nstages: [dataset, identification, control]\nplant:\n  name: quadruple_tank\n"
               "control:\n  setpoints: [7, 6.4, 7]\n",
               {},
               "has 3 value(s); it needs at least one set-point of 2 value(s) each (y1, y2, one set-point after the "
               "other)",
               "s.yaml:6:14",
               "'control.setpoints'"});
  r.push_back({"quadruple_tank_list_length",
               "name: x\nplant:\n  name: quadruple_tank\n  options: {valve_splits: [0.5]}\n",
               {},
               "it needs 2 (one per pump)",
               "s.yaml:3:9",
               "valve_splits has 1 entries"});
  r.push_back({"tank_empty_initial_input",
               FixtureControl("  initial_input: [1]\n"),
               {},
               "is outside the plant's input range",
               "s.yaml:13:18",
               "'control.initial_input'"});
  r.push_back({"setpoint_unreachable",
               FixtureControl("  setpoints: [7, 12]\n"),
               {},
               "is not reachable by the model",
               "s.yaml:13:14",
               "'control.setpoints'"});
  // ---- plant disturbances and mismatch (control.disturbances, control.plant_parameters) -----------
  r.push_back({"disturbance_malformed",
               FixtureControl("  disturbances: ['q2_mL_s to 0.4 at 1000']\n"),
               {},
               "must read '<parameter> = <value> at <t> s'",
               "s.yaml:13:",
               "'control.disturbances'"});
  r.push_back({"disturbance_unknown_parameter",
               FixtureControl("  disturbances: ['q9_mL_s = 0.4 at 1000 s']\n"),
               {},
               "the plant has no parameter",
               "s.yaml:13:",
               "'control.disturbances'"});
  r.back().detail = "allowed: q1_mL_s, q2_mL_s";
  r.push_back({"disturbance_empties_tank",
               FixtureControl("  disturbances: ['q1_mL_s = 5 at 1000 s']\n"),
               {},
               "empties the tank",
               "s.yaml:13:",
               "'control.disturbances'"});
  r.push_back({"disturbance_after_end",
               FixtureControl("  disturbances: ['q2_mL_s = 0.4 at 1e7 s']\n"),
               {},
               "starts after the last sample boundary of the run",
               "s.yaml:13:",
               "'control.disturbances'"});
  r.push_back({"disturbances_overlapping",
               FixtureControl("  disturbances: ['q2_mL_s = 0.4 at 1000 s over 500 s', 'q2_mL_s = 0.5 at 1200 s']\n"),
               {},
               "changes of one parameter must not overlap",
               "s.yaml:13:",
               "'control.disturbances'"});
  r.push_back({"disturbance_mapping_missing_field",
               FixtureControl("  disturbances: [{parameter: q2_mL_s, value: 0.4}]\n"),
               {},
               "field 'at_s' is missing (allowed: parameter, value, at_s, ramp_s)",
               "s.yaml:13:",
               "'control.disturbances'"});
  r.push_back({"disturbance_mapping_unknown_field",
               FixtureControl("  disturbances: [{parameter: q2_mL_s, value: 0.4, at: 1000}]\n"),
               {},
               "unknown field 'at' (allowed: parameter, value, at_s, ramp_s)",
               "s.yaml:13:",
               "'control.disturbances'"});
  r.push_back({"disturbance_mapping_nested_value",
               FixtureControl("  disturbances: [{parameter: q2_mL_s, value: [0.4], at_s: 1000}]\n"),
               {},
               "items must be plain values or mappings of plain names and values (a value is not plain)",
               "s.yaml:13:",
               "'control.disturbances'"});
  r.push_back({"plant_parameters_mapping_unknown_field",
               FixtureControl("  plant_parameters: [{parameter: pk2, value: 10.4, at_s: 5}]\n"),
               {},
               "unknown field 'at_s' (allowed: parameter, value)",
               "s.yaml:13:",
               "'control.plant_parameters'"});
  r.push_back({"plant_parameters_pk_order",
               FixtureControl("  plant_parameters: ['pk1 = 11']\n"),
               {},
               "not below pk2",
               "s.yaml:13:",
               "'control.plant_parameters'"});
  r.push_back({"plant_parameters_malformed",
               FixtureControl("  plant_parameters: ['pk2: 10.4']\n"),
               {},
               "must read '<parameter> = <value>'",
               "s.yaml:13:",
               "'control.plant_parameters'"});
  // ---- output constraints (mpc.output_min, mpc.output_max, mpc.output_tightening) ------------------
  r.push_back({"output_bounds_wrong_count",
               FixtureControl("mpc:\n  output_max: [7.8, 8]\n"),
               {},
               "give one per output",
               "s.yaml:14:",
               "'mpc.output_max'"});
  r.push_back({"output_bounds_crossed",
               FixtureControl("mpc:\n  output_min: [8]\n  output_max: [7]\n"),
               {},
               "must be < mpc.output_max",
               "s.yaml:14:",
               "'mpc.output_min'"});
  r.push_back({"output_tightening_without_mismatch",
               FixtureControl("mpc:\n  output_max: [7.8]\n  output_tightening: rho_w\n"),
               {},
               "needs the mismatch stage",
               "s.yaml:15:",
               "'mpc.output_tightening'"});
  r.push_back({"output_bounds_with_bound_only_solver",
               FixtureControl("mpc:\n  output_max: [7.8]\n"),
               {"--set", "control.pairs=[lstm_observer/projected_newton]"},
               "need a solver with general constraints",
               "--set control.pairs=[lstm_observer/projected_newton]",
               "'control.pairs'"});
  // ---- data files ---------------------------------------------------------------------------------
  auto data_row = [&](const std::string& name, const std::string& file, const std::string& fragment,
                      std::function<void(const std::string&)> prepare) {
    r.push_back({name, FileScenario(file), {}, fragment, "s.yaml:6:9: 'dataset.file'", file, std::move(prepare)});
  };
  auto from_good_mat = [](std::function<void(std::string*)> edit) {
    return [edit](const std::string& dir) {
      issmpc::SaveDataset(SmallDataset(), dir + "/good.mat");
      std::string bytes = ReadText(dir + "/good.mat");
      edit(&bytes);
      WriteText(dir + "/data.mat", bytes);
      fs::remove(dir + "/good.mat");
    };
  };
  auto from_good_csv = [](std::function<void(std::string*)> edit) {
    return [edit](const std::string& dir) {
      issmpc::SaveDataset(SmallDataset(), dir + "/good.csv");
      std::string text = ReadText(dir + "/good.csv");
      edit(&text);
      WriteText(dir + "/data.csv", text);
      fs::remove(dir + "/good.csv");
    };
  };
  auto replace_field = [](std::string* text, int line, int field, const std::string& value) {
    std::size_t pos = 0;
    for (int l = 1; l < line; ++l) pos = text->find('\n', pos) + 1;
    for (int f = 0; f < field; ++f) pos = text->find(',', pos) + 1;
    const std::size_t end = text->find_first_of(",\n", pos);
    text->replace(pos, end - pos, value);
  };
  data_row("mat_missing", "data.mat", "no such file", [](const std::string&) {});
  data_row("mat_empty", "data.mat", "not a MATLAB .mat file or corrupt",
           from_good_mat([](std::string* b) { b->clear(); }));
  data_row("mat_truncated", "data.mat", "truncated", from_good_mat([](std::string* b) { b->resize(b->size() / 2); }));
  data_row("mat_garbage", "data.mat", "not a MATLAB .mat file or corrupt", from_good_mat([](std::string* b) {
             for (std::size_t i = 0; i < b->size(); ++i) (*b)[i] = static_cast<char>((i * 7919 + 13) & 0xff);
           }));
  data_row("mat_damaged_compressed_data", "data.mat", "damaged compressed data", from_good_mat([](std::string* b) {
             for (std::size_t i = 150; i < 160 && i < b->size(); ++i) (*b)[i] = static_cast<char>(~(*b)[i]);
           }));
  data_row("mat_nan_sample", "data.mat", "is NaN", [](const std::string& dir) {
    auto vars = MatSplits(60);
    vars[1].data[17] = std::nan("");  // Y_train, k = 17
    WriteMat5(dir + "/data.mat", vars);
  });
  data_row("mat_inf_sample", "data.mat", "is +Inf", [](const std::string& dir) {
    auto vars = MatSplits(60);
    vars[0].data[3] = INFINITY;  // U_train, k = 3
    WriteMat5(dir + "/data.mat", vars);
  });
  data_row("mat_u_y_lengths_differ", "data.mat", "samples but", [](const std::string& dir) {
    auto vars = MatSplits(60);
    vars[1].rows = 50;
    vars[1].data.resize(50);
    WriteMat5(dir + "/data.mat", vars);
  });
  data_row("mat_missing_variable", "data.mat", "is missing (a data set file needs", [](const std::string& dir) {
    auto vars = MatSplits(60);
    vars.pop_back();  // Y_test
    WriteMat5(dir + "/data.mat", vars);
  });
  data_row("csv_missing", "data.csv", "no such file", [](const std::string&) {});
  data_row("csv_empty", "data.csv", "the file is empty", from_good_csv([](std::string* t) { t->clear(); }));
  data_row("csv_truncated", "data.csv", "fields but the header", from_good_csv([](std::string* t) {
             t->resize(t->rfind(',', t->find('\n', t->size() / 2)));  // a row cut short: a field less
           }));
  data_row("csv_garbage", "data.csv", "expected the first line", from_good_csv([](std::string* t) {
             for (std::size_t i = 0; i < t->size(); ++i) (*t)[i] = static_cast<char>(0x80 + (i * 31) % 0x7f);
           }));
  data_row("csv_nan_sample", "data.csv", "is NaN",
           from_good_csv([&](std::string* t) { replace_field(t, 9, 5, "nan"); }));
  data_row("csv_inf_sample", "data.csv", "is -Inf",
           from_good_csv([&](std::string* t) { replace_field(t, 9, 4, "-inf"); }));
  data_row("csv_not_a_number", "data.csv", "is not a number",
           from_good_csv([&](std::string* t) { replace_field(t, 9, 5, "7;1"); }));
  data_row("csv_two_inputs", "data.csv", "output(s), but plant", [](const std::string& dir) {
    issmpc::Dataset d = SmallDataset();
    d.input_names = {"q3", "q2"};
    for (auto* split : {&d.train, &d.validation, &d.test}) {
      Eigen::MatrixXd u(60, 2);
      u.col(0) = (*split)[0].u.col(0);
      u.col(1).setConstant(0.55);
      (*split)[0].u = u;
    }
    d.FitNormalization(Eigen::Vector2d(12.5, 0.5), Eigen::Vector2d(17.0, 0.6));
    issmpc::SaveDataset(d, dir + "/data.csv");
  });
  data_row("csv_unknown_split", "data.csv", "unknown split",
           from_good_csv([&](std::string* t) { replace_field(t, 9, 0, "training"); }));
  data_row("mat_u_y_columns_differ", "data.mat", "one column per experiment: the number of columns must match",
           [](const std::string& dir) {
             auto vars = MatSplits(60);
             vars[2].cols = 2;  // U_val: two experiments, Y_val one
             vars[2].data.insert(vars[2].data.end(), vars[2].data.begin(), vars[2].data.end());
             WriteMat5(dir + "/data.mat", vars);
           });
  data_row("data_unknown_extension", "data.txt", "unknown data set file type",
           [](const std::string& dir) { WriteText(dir + "/data.txt", "1,2,3\n"); });
  r.push_back({"data_file_not_given",
               "name: census\nstages: [dataset]\ndataset:\n  source: file\n",
               {},
               "is required when dataset.source is 'file'",
               "s.yaml",
               "'dataset.file'"});
  // ---- model files --------------------------------------------------------------------------------
  auto model_row = [&](const std::string& name, const std::string& fragment, const std::string& detail,
                       std::function<void(json*)> edit) {
    r.push_back({name,
                 ControlScenario("model.json"),
                 {},
                 fragment,
                 "s.yaml:10:15: 'identification.model_file'",
                 "model.json",
                 [edit](const std::string& dir) {
                   json j = FixtureJson();
                   edit(&j);
                   WriteJson(dir + "/model.json", j);
                 }});
    r.back().detail = detail;
  };
  // Keys a model file decides (its class, its shape), written otherwise.
  r.push_back({"model_class_conflicts_with_file",
               FixtureControl(),
               {"--set", "identification.model=gru"},
               "the file's class is the model's",
               "--set identification.model=gru",
               "'identification.model'"});
  r.push_back({"model_shape_conflicts_with_file",
               FixtureControl(),
               {"--set", "identification.nx=8"},
               "the file's shape is the model's",
               "--set identification.nx=8",
               "'identification.nx'"});
  r.push_back({"model_missing",
               ControlScenario("model.json"),
               {},
               "no such file",
               "s.yaml:10:15: 'identification.model_file'",
               "model.json"});
  r.push_back(
      {"model_not_json",
       ControlScenario("model.json"),
       {},
       "not a valid JSON model file",
       "s.yaml:10:15: 'identification.model_file'",
       "model.json",
       [](const std::string& dir) { WriteText(dir + "/model.json", "{\"format\": \"issmpc-lstm\", \"nx\": 7,"); }});
  model_row("model_wrong_format", "must be \"issmpc-model\" (any model class) or \"issmpc-lstm\"", "field 'format'",
            [](json* j) { (*j)["format"] = "keras"; });
  model_row("model_wrong_version", "must be 1 (this issmpc reads version 1)", "field 'version'",
            [](json* j) { (*j)["version"] = 2; });
  model_row("model_missing_field", "is missing", "field 'weights.U_f'", [](json* j) { (*j)["weights"].erase("U_f"); });
  model_row("model_missing_normalization", "is missing", "field 'normalization'",
            [](json* j) { j->erase("normalization"); });
  model_row("model_wrong_shape_rows", "must be a list of", "'weights.U_f' must be a list of 7 rows (7 × 7), got 6",
            [](json* j) { (*j)["weights"]["U_f"].erase(0); });
  model_row("model_wrong_shape_cols", "must hold", "'weights.U_c[2]' must hold 7 numbers",
            [](json* j) { (*j)["weights"]["U_c"][2].erase(0); });
  model_row("model_wrong_dimension", "must be an integer >= 1 and <= 10000", "field 'nx'",
            [](json* j) { (*j)["nx"] = 0; });
  model_row("model_null_weight", "is not finite (null/NaN)", "'weights.W_f[0][0]'",
            [](json* j) { (*j)["weights"]["W_f"][0][0] = nullptr; });
  model_row("model_string_weight", "must be a number", "'weights.b_o[3]'",
            [](json* j) { (*j)["weights"]["b_o"][3] = "NaN"; });
  model_row("model_bad_normalization", "must have max > min", "field 'normalization'",
            [](json* j) { (*j)["normalization"]["y_max"][0] = 5.0; });
  model_row("model_two_inputs", "holds a model with", "2 input(s)", [](json* j) {
    (*j)["nu"] = 2;
    for (const char* g : {"W_f", "W_i", "W_o", "W_c"})
      for (auto& row : (*j)["weights"][g]) row.push_back(0.0);
    (*j)["normalization"]["u_min"].push_back(0.0);
    (*j)["normalization"]["u_max"].push_back(1.0);
  });
  // A model of another plant: another sample time, other signal names.
  model_row("model_other_sample_time", "was identified at model file field 'sample_time_s'", "= 5 s",
            [](json* j) { (*j)["sample_time_s"] = 5.0; });
  model_row("model_other_input_names", "the model was made for another plant's signals",
            "field 'input_names' = [q2], but plant 'ph_reactor' has [q3]",
            [](json* j) { (*j)["input_names"] = {"q2"}; });
  model_row("model_other_output_names", "the model was made for another plant's signals", "field 'output_names' = [h]",
            [](json* j) { (*j)["output_names"] = {"h"}; });
  // lstm_observer needs a δISS model (Prop. 3); scaling every weight by 8 breaks Prop. 2's condition.
  model_row("model_not_delta_iss", "the model is not δISS", "r1 = ", [](json* j) {
    for (const char* g : {"W_f", "W_i", "W_o", "W_c", "U_f", "U_i", "U_o", "U_c"})
      for (auto& row : (*j)["weights"][g])
        for (auto& v : row) v = 8.0 * v.get<double>();
  });
  // ---- command line and sweeps --------------------------------------------------------------------
  r.push_back({"cli_run_id_with_slash", D, {"--run-id", "a/b"}, "must be a plain folder name", "--run-id", "'a/b'"});
  r.push_back(
      {"cli_shard_without_sweep", D, {"--shard", "1/2"}, "has no 'sweep' section to split", "--shard 1/2", "'sweep'"});
  r.push_back({"sweep_bad_case",
               FixtureControl("sweep:\n  mpc.horizon_steps: [5, 0]\n"),
               {},
               "is out of range: must be",
               "sweep case c001",
               "'mpc.horizon_steps'"});
  r.push_back(
      {"sweep_name_axis", D + "sweep:\n  name: [a, b]\n", {}, "cannot be swept", "s.yaml:11:3", "'sweep.name'"});
  r.push_back({"sweep_set_on_swept_key",
               FixtureControl("sweep:\n  mpc.horizon_steps: [5, 10]\n"),
               {"--set", "mpc.horizon_steps=20"},
               "is swept",
               "--set mpc.horizon_steps=20",
               "'mpc.horizon_steps'"});
  r.push_back({"sweep_bad_shard",
               FixtureControl("sweep:\n  seed: [1, 2]\n"),
               {"--run-id", "x", "--shard", "3/2"},
               "expected I/N with 1 <= I <= N",
               "--shard '3/2'",
               "--shard 2/3"});
  // ---- bytes that are not text (a binary or mis-encoded file): quoted as '?', never raw -----------
  r.push_back({"type_binary_value",
               "name: x\nseed: \xff\xfe\x01\n",
               {},
               "must be an integer",
               "s.yaml:2:7",
               "got '" + std::string(3, '?') + "'"});
  r.push_back({"key_binary",
               "name: x\ns\xff"
               "ed: 1\n",
               {},
               "did you mean",
               "s.yaml:2:1",
               "unknown key 's?ed'"});
  // ---- more cross-key rules ------------------------------------------------------------------------
  r.push_back({"noise_std_wrong_length",
               D,
               {"--set", "plant.output_noise_std=[0.1, 0.2]"},
               "entries; give one for all",
               "--set plant.output_noise_std=[0.1, 0.2]",
               "'plant.output_noise_std'"});
  r.push_back({"figure_experiment_out_of_range",
               D,
               {"--set", "dataset.figure_experiment=3"},
               "split has",
               "--set dataset.figure_experiment=3",
               "'dataset.figure_experiment'"});
  r.push_back({"mismatch_washout_not_shorter",
               FixtureControl(),
               {"--set", "stages=[dataset, identification, mismatch]", "--set", "mismatch.washout_steps=300"},
               "must be shorter than mismatch.horizon_steps",
               "--set mismatch.washout_steps=300",
               "'mismatch.washout_steps'"});
  r.push_back({"stages_identification_without_dataset",
               D,
               {"--set", "stages=[identification]"},
               "lists 'identification' without 'dataset'",
               "--set stages=[identification]",
               "'stages'"});
  r.push_back({"pairs_twice",
               FixtureControl(),
               {"--set", "control.pairs=[ekf/ipopt, ekf/ipopt]"},
               "twice",
               "--set control.pairs=[ekf/ipopt, ekf/ipopt]",
               "'control.pairs'"});
  r.push_back({"initial_input_wrong_count",
               FixtureControl("  initial_input: [15, 15]\n"),
               {},
               "value(s); the plant has",
               "s.yaml:13:18",
               "'control.initial_input'"});
  r.push_back({"observer_option_out_of_range",
               FixtureControl("observers:\n  ekf:\n    measurement_noise_variance: [0]\n"),
               {},
               "is out of range: must be",
               "s.yaml:15:",
               "'observers.ekf.measurement_noise_variance[0]'"});
  r.push_back({"ukf_sigma_point_out_of_range",
               FixtureControl("observers:\n  ukf:\n    sigma_point_alpha: 0\n"),
               {},
               "is out of range: must be",
               "s.yaml:15:",
               "'observers.ukf.sigma_point_alpha'"});
  r.push_back({"trainer_option_out_of_range",
               D + "trainer:\n  name: rmsprop\n  options: {learning_rate: 0}\n",
               {"--set", "stages=[dataset, identification]"},
               "is out of range: must be",
               "s.yaml:12:",
               "'trainer.options.learning_rate'"});
  // ---- counts derived from several keys: computed before the run, never overflowing ----------------
  r.push_back({"dataset_samples_above_limit",
               D,
               {"--set", "dataset.samples_per_experiment=10000000", "--set", "dataset.train_experiments=100"},
               "above the limit of",
               "--set dataset.samples_per_experiment=10000000",
               "'dataset.samples_per_experiment'"});
  r.back().detail = "gives 1.02e+09 samples";
  r.push_back({"closed_loop_samples_above_limit",
               FixtureControl("  hold_time_s: [1e12]\n"),
               {},
               "above the limit of",
               "s.yaml:13:16",
               "'control.hold_time_s'"});
  r.back().detail = "samples of a closed loop";
  r.push_back({"mismatch_scenarios_from_epsilon_above_limit",
               FixtureControl(),
               {"--set", "stages=[dataset, identification, mismatch]", "--set", "mismatch.epsilon=1e-9"},
               "above the limit of",
               "--set mismatch.epsilon=1e-9",
               "'mismatch.epsilon'"});
  r.back().detail = "scenarios of a run";
  r.push_back({"mismatch_samples_above_limit",
               FixtureControl(),
               {"--set", "stages=[dataset, identification, mismatch]", "--set", "mismatch.scenarios=100000000", "--set",
                "mismatch.horizon_steps=1000"},
               "above the limit of",
               "--set mismatch.scenarios=100000000",
               "'mismatch.scenarios'"});
  r.back().detail = "plant samples of the mismatch stage";
  // ---- a sample time shorter than the plant's integrator can step (CVODE's h² underflows) ---------
  r.push_back({"sample_time_below_plant_minimum",
               D,
               {"--set", "plant.sample_time_s=1e-160"},
               "can be advanced by",
               "--set plant.sample_time_s=1e-160",
               "'plant.sample_time_s'"});
  r.back().detail = "1e-150 s plant 'ph_reactor' can be advanced by (CVODE squares its step size";
  // ---- pairs in threads with a plugin that is not thread-safe (Ipopt's MUMPS) ---------------------
  r.push_back({"parallel_pairs_sharing_ipopt",
               FixtureControl("  parallel_pairs: true\n"),
               {"--set", "control.pairs=[lstm_observer/ipopt, ekf/ipopt]"},
               "which is not thread-safe",
               "s.yaml:13:",
               "'control.parallel_pairs'"});
  r.back().detail = "2 pairs (lstm_observer/ipopt, ekf/ipopt) use the mpc_solver 'ipopt' plugin";
  // ---- the same, with one Ipopt inside an observer (the mhe's window solver, Observer::InnerPlugins) --
  r.push_back({"parallel_pairs_sharing_ipopt_inside_mhe",
               FixtureControl("  parallel_pairs: true\nobservers:\n  mhe: {solver: ipopt}\n"),
               {"--set", "control.pairs=[mhe/projected_newton, ekf/ipopt]"},
               "which is not thread-safe",
               "s.yaml:13:",
               "'control.parallel_pairs'"});
  r.back().detail = "2 pairs (mhe/projected_newton, ekf/ipopt) use the mpc_solver 'ipopt' plugin";
  r.push_back({"plant_lstm_corrupt_model_file",
               "name: x\nplant:\n  name: lstm\n  options: {model_file: bad.json}\n",
               {},
               "is not a usable model file",
               "s.yaml:3:9",
               "bad.json",
               [](const std::string& dir) { WriteText(dir + "/bad.json", "\x89PNG\r\n\x1a\n"); }});
  return r;
}

struct Outcome {
  int status = -1;
  std::string err;
};

std::string Quote(const std::string& s) {
  std::string q = "'";
  for (char c : s) q += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return q + "'";
}

Outcome RunRow(const Row& row, const std::string& dir) {
  const std::string scenario = row.name == "scenario_missing" ? "nope.yaml" : "s.yaml";
  // Only the build's plugins (a module from ISSMPC_PLUGIN_PATH could add a warning line).
  std::string cmd =
      "cd " + Quote(dir) + " && env -u ISSMPC_PLUGIN_PATH " + Quote(issmpc::test::CliPath()) + " run " + scenario;
  for (const auto& a : row.args) cmd += " " + Quote(a);
  cmd += " --results " + Quote(dir + "/results") + " --quiet >" + Quote(dir + "/stdout.txt") + " 2>" +
         Quote(dir + "/stderr.txt");
  const int st = std::system(cmd.c_str());
  Outcome o;
  o.status = WIFEXITED(st) ? WEXITSTATUS(st) : 128 + (WIFSIGNALED(st) ? WTERMSIG(st) : 0);
  o.err = ReadText(dir + "/stderr.txt");
  return o;
}

bool Contains(const std::string& s, const std::string& part) { return s.find(part) != std::string::npos; }

/// A message fit for a terminal: valid UTF-8 without control characters (the final newline apart).
bool Printable(const std::string& s) {
  for (std::size_t i = 0; i < s.size();) {
    const auto c = static_cast<unsigned char>(s[i]);
    if (c < 0x80) {
      if ((c < 0x20 && c != '\n') || c == 0x7f) return false;
      ++i;
      continue;
    }
    const std::size_t len = (c & 0xe0) == 0xc0 ? 2 : (c & 0xf0) == 0xe0 ? 3 : (c & 0xf8) == 0xf0 ? 4 : 0;
    if (len == 0 || c < 0xc2 || c > 0xf4 || i + len > s.size()) return false;
    for (std::size_t k = 1; k < len; ++k) {
      if ((static_cast<unsigned char>(s[i + k]) & 0xc0) != 0x80) return false;
    }
    i += len;
  }
  return true;
}

int FilesUnder(const std::string& dir) {
  std::error_code ec;
  if (!fs::exists(dir, ec)) return 0;
  int n = 0;
  for (auto it = fs::recursive_directory_iterator(dir, ec); it != fs::recursive_directory_iterator(); ++it) ++n;
  return n;
}

TEST(BadInputCensus, EveryBadInputIsRefusedWithALocatedMessageAndNothingWritten) {
  const std::vector<Row> rows = Rows();
  const std::string errors_doc = ReadText(issmpc::test::SourceDir() + "/docs/errors.md");
  ASSERT_FALSE(errors_doc.empty()) << "docs/errors.md is missing";
  const std::string root = issmpc::test::TempDir("census");
  int handled = 0, known = 0;
  std::vector<std::string> names;
  for (const Row& row : rows) {
    SCOPED_TRACE("row " + row.name);
    ASSERT_EQ(std::count(names.begin(), names.end(), row.name), 0) << "duplicated row name";
    names.push_back(row.name);
    const std::string dir = root + "/" + row.name;
    fs::create_directories(dir);
    WriteText(dir + "/s.yaml", row.yaml);
    if (row.prepare) row.prepare(dir);
    const Outcome o = RunRow(row, dir);
    const std::string prefix = "issmpc: error: ";
    const bool one_line = !o.err.empty() && o.err.find('\n') == o.err.size() - 1 && Printable(o.err);
    const bool status_ok = o.status == row.exit_status;
    const bool fragment_ok = Contains(o.err, row.fragment) && Contains(o.err, row.detail);
    const bool located = o.err.rfind(prefix + row.where, 0) == 0 && Contains(o.err, row.what);
    const int written = FilesUnder(dir + "/results");
    const bool ok = status_ok && one_line && fragment_ok && located && written == 0;
    handled += ok;
    // ISSMPC_CENSUS_PRINT=1 prints every row's outcome (the raw material of docs/errors.md).
    if (std::getenv("ISSMPC_CENSUS_PRINT")) std::cout << row.name << " [" << o.status << "] " << o.err;
    // The doc lists every message: the fragment must appear in docs/errors.md verbatim.
    EXPECT_TRUE(Contains(errors_doc, row.fragment)) << "docs/errors.md does not list '" << row.fragment << "'";
    if (!row.known_issue.empty()) {
      known += !ok;
      std::cout << (ok ? "known issue now handled (drop its known_issue): " : "known unhandled: ") << row.name << ": "
                << row.known_issue << "\n  got status " << o.status << ": " << o.err;
      EXPECT_LT(o.status, 128) << "crashed: " << o.err;
      continue;
    }
    EXPECT_EQ(o.status, row.exit_status) << o.err;
    EXPECT_TRUE(one_line) << "stderr must be exactly one printable line:\n" << o.err;
    EXPECT_TRUE(fragment_ok) << "expected '" << row.fragment << "' and '" << row.detail << "' in: " << o.err;
    EXPECT_TRUE(located) << "expected a message starting '" << prefix << row.where << "' naming '" << row.what
                         << "': " << o.err;
    EXPECT_EQ(written, 0) << "files written under " << dir << "/results";
  }
  EXPECT_GE(static_cast<int>(rows.size()), 45);
  std::cout << "census: " << rows.size() << " bad inputs, " << handled << " handled with a located message"
            << (known ? " (" + std::to_string(known) + " known unhandled)" : std::string()) << "\n";
  fs::remove_all(root);
}

}  // namespace
