// The scenario schema: every key a scenario file may hold, with its type, default, range and
// meaning. docs/scenario-format.md documents the same keys; `issmpc schema` prints this table.
#include "issmpc/scenario.h"

namespace issmpc {

const ScenarioSchema& GetScenarioSchema() {
  static const ScenarioSchema schema = [] {
    using S = OptionSpec;
    ScenarioSchema s;
    auto& k = s.keys;
    // ---- top level --------------------------------------------------------------------------------
    k.push_back(S::String("name", "", "Scenario name; results go to results/<name>/<run id>/. Default: the file name without extension."));
    k.push_back(S::String("description", "", "Free text, copied to summary.json."));
    k.push_back(S::Int("seed", 1, "Seed of every random choice of the run (excitation, noise, initial states). Same seed, same numbers.", 0));
    k.push_back(S::StringList("stages", {"dataset"}, "Stages to run, in pipeline order.", {"dataset"}, 1));
    // ---- plant ------------------------------------------------------------------------------------
    k.push_back(S::String("plant.name", "ph_reactor", "Plant plugin (see `issmpc plugins`)."));
    k.push_back(S::Double("plant.sample_time_s", 10.0, "Sampling time Ts in seconds; inputs are held constant over each sample (zero-order hold). Paper: 10 s.", 0.0, 1.0e6, true));
    k.push_back(S::DoubleList("plant.input_noise_std", {0.02}, "Std of the Gaussian noise added to the recorded input, physical units, one per input or one for all (ERRATA.md item 5: 0.02).", 0.0));
    k.push_back(S::DoubleList("plant.output_noise_std", {0.02}, "Std of the Gaussian noise added to the measured output, physical units, one per output or one for all (ERRATA.md item 5: 0.02 pH).", 0.0));
    s.plugin_sections.push_back({"plant", PluginCategory::kPlant, "ph_reactor"});
    // ---- dataset ----------------------------------------------------------------------------------
    k.push_back(S::String("dataset.source", "generate", "'generate': excite the plant and record; 'file': load a .mat or .csv data set (e.g. a previous run's dataset.mat).", {"generate", "file"}));
    k.push_back(S::String("dataset.file", "", "Data set file for source 'file' (.mat with U_train, Y_train, U_val, Y_val, U_test, Y_test; or issmpc .csv). Relative paths are taken from the working directory."));
    k.push_back(S::Int("dataset.train_experiments", 15, "Number of training experiments (paper: 15).", 1, 10000));
    k.push_back(S::Int("dataset.validation_experiments", 4, "Number of validation experiments (paper: 4).", 1, 10000));
    k.push_back(S::Int("dataset.test_experiments", 1, "Number of test experiments (paper: 1).", 1, 10000));
    k.push_back(S::Int("dataset.samples_per_experiment", 2000, "Samples N_s per experiment (paper: 2000).", 2, 10000000));
    k.push_back(S::String("dataset.excitation", "mprs", "Input signal: 'mprs' multilevel pseudo-random signal; 'steps' a random level every hold_max_samples; 'constant' the middle of the range.", {"mprs", "steps", "constant"}));
    k.push_back(S::Int("dataset.hold_min_samples", 30, "MPRS: shortest hold of a level, samples (ERRATA.md item 5: 30).", 1, 1e9));
    k.push_back(S::Int("dataset.hold_max_samples", 100, "MPRS: longest hold of a level, samples (ERRATA.md item 5: 100).", 1, 1e9));
    k.push_back(S::DoubleList("dataset.input_min", {}, "Lowest excitation level per input, physical units; empty: the plant's input range."));
    k.push_back(S::DoubleList("dataset.input_max", {}, "Highest excitation level per input, physical units; empty: the plant's input range."));
    k.push_back(S::String("dataset.initial_state", "random_steady_state", "Initial state of each experiment: 'random_steady_state' (steady state of a uniformly drawn input, as the paper) or 'first_input_steady_state'.", {"random_steady_state", "first_input_steady_state"}));
    k.push_back(S::StringList("dataset.save", {"mat", "csv"}, "Formats in which the data set is written to the run folder.", {"mat", "csv"}));
    k.push_back(S::String("dataset.figure_split", "test", "Split of the experiment shown in the data set figure.", {"train", "validation", "test"}));
    k.push_back(S::Int("dataset.figure_experiment", 0, "Index (from 0) of the experiment shown in the data set figure.", 0, 1e9));
    return s;
  }();
  return schema;
}

}  // namespace issmpc
