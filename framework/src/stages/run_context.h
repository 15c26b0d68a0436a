#pragma once
// Internal to the framework: what the stages of one run share. Not a public header (it uses
// nlohmann::json, which stays out of the public API).
#include <chrono>
#include <fstream>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "issmpc/dataset.h"
#include "issmpc/model_file.h"
#include "issmpc/plant.h"
#include "issmpc/plot.h"
#include "issmpc/plugin.h"
#include "issmpc/progress.h"
#include "issmpc/run_options.h"
#include "issmpc/scenario.h"
#include "issmpc/text.h"

namespace issmpc::internal {

/// A stage failed for a reason that is not the user's input (e.g. the plant integrator failed).
class StageError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

class RunContext {
 public:
  RunContext(const Scenario& scenario, const PluginRegistry& registry, const RunOptions& options, std::string dir);

  const Scenario& scenario;
  const PluginRegistry& registry;
  const RunOptions& options;
  const std::string dir;

  /// Numbers that must be identical run after run for the same scenario and seed.
  nlohmann::json summary;
  /// Wall-clock timings (kept apart: they differ between runs).
  nlohmann::json timing;

  std::string Path(const std::string& relative) const;  ///< dir/relative (creates parent folders)
  void Log(const std::string& line);                    ///< run.log, and stderr unless quiet
  /// Draws `figure` as figures/<stem>.<format> for each of output.figure_formats; with
  /// output.figures false nothing at all (no folder, no gnuplot).
  void DrawFigure(const Figure& figure, const std::string& stem) const;
  bool progress_enabled() const;
  int jobs() const;

  /// A new plant from the scenario's `plant` section.
  std::unique_ptr<Plant> MakePlant() const;

  // Artifacts handed from stage to stage.
  std::optional<Dataset> dataset;
  /// The model of any class (identification: trained or loaded; the later stages read it).
  std::optional<ModelFile> model;

 private:
  std::ofstream log_;
  std::mutex log_mu_;
};

/// Stage entry points (stage_*.cpp). Validate*() run before the run folder exists.
/// Checks the dataset keys; for source 'file' it loads the file into *loaded (so a bad file fails
/// before the run folder exists, and the file is read once).
void ValidateDatasetStage(const Scenario& scenario, const PluginRegistry& registry, std::optional<Dataset>* loaded);
void RunDatasetStage(RunContext& ctx);

/// Checks the identification keys; loads identification.model_file into *loaded when set.
void ValidateIdentificationStage(const Scenario& scenario, const PluginRegistry& registry,
                                 std::optional<ModelFile>* loaded);
void RunIdentificationStage(RunContext& ctx);
void ValidateMismatchStage(const Scenario& scenario, const PluginRegistry& registry,
                           const std::optional<ModelFile>& loaded);
void RunMismatchStage(RunContext& ctx);
/// Checks the control keys and plugin pairs; with a loaded model also its δISS and the set-points.
void ValidateControlStage(const Scenario& scenario, const PluginRegistry& registry,
                          const std::optional<ModelFile>& model);
void RunControlStage(RunContext& ctx);

/// Smallest K with K ≥ (2/ε)(ln(1/β) + d), d = the number of outputs, one bound ρ_w,j each
/// (docs/paper-notes.md#scenario-count; the paper's single output: d = 1).
long long ScenarioCount(double epsilon, double beta, int outputs = 1);

/// A double for the stages' messages and logs: 4 significant digits unless told ("10", "0.0525", "96.52").
inline std::string Num(double v, int significant = 4) { return issmpc::Num(v, significant); }

/// Of the keys a derived quantity comes from, the first one the user wrote (in the file or with
/// --set), so a message about the quantity points at a value the user can change; the first key when
/// all are defaults.
std::string WrittenKey(const Scenario& scenario, const std::vector<std::string>& keys);

/// Refuses plant.sample_time_s below the plant's PlantInfo::min_sample_time_s (the shortest step its
/// integrator handles), naming the limit and the plant's reason.
void CheckSampleTime(const Scenario& scenario, const Plant& plant);

/// A count derived from several keys (samples = experiments × samples per experiment, …), computed in
/// long double by the caller so that it cannot overflow. Above `limit` it throws InputError located at
/// WrittenKey(keys): "'<key>' gives <count> <what> (<terms>), above the limit of <limit> <what> <why>".
/// `terms` names every key with its value; `why` says what the limit protects (int counts, memory).
void CheckDerivedCount(const Scenario& scenario, const std::vector<std::string>& keys, long double count,
                       long double limit, const std::string& what, const std::string& terms, const std::string& why);

/// The model a run's stages will work on, for their validation: the loaded one (a copy), or one of the
/// class to be trained (identification.model) in the scenario's layers (n_u = n_y = 1: its class,
/// capabilities, state size and MPC kernel are what the checks need).
std::unique_ptr<RecurrentModel> ModelForChecks(const Scenario& sc, const PluginRegistry& registry,
                                               const std::optional<ModelFile>& loaded);
/// Refuses the scenario at `key` (InputError, exit 2) when the model's class lacks `capability`, with
/// RecurrentModel::Lacks's message naming the class, the capability and `needed_for`.
void RequireCapability(const Scenario& sc, const std::string& key, const RecurrentModel& model,
                       ModelCapability capability, const std::string& needed_for);

/// identification.layers as whole numbers, checked against identification.nx when both are written
/// (InputError located at the key); empty when identification.layers is (then the shape is [nx]).
std::vector<int> LayersFrom(const Scenario& sc);

/// Json of an Eigen vector.
nlohmann::json ToJson(const Eigen::VectorXd& v);

}  // namespace issmpc::internal
