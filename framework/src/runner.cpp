#include "issmpc/runner.h"

#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <cstring>
#include <ctime>
#include <filesystem>
#include <iostream>

#include "issmpc/error.h"
#include "issmpc/files.h"
#include "issmpc/parallel.h"
#include "run_context.h"

namespace issmpc {
namespace fs = std::filesystem;
using internal::RunContext;

namespace internal {

Progress::Progress(std::string label, int total, bool enabled)
    : label_(std::move(label)), total_(total), enabled_(enabled && ::isatty(2)),
      start_(std::chrono::steady_clock::now()) {}
Progress::~Progress() { Finish(); }
void Progress::Tick(int done) {
  if (!enabled_) return;
  std::lock_guard<std::mutex> lock(mu_);
  const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
  std::fprintf(stderr, "\r[%s] %d/%d  %.1f s", label_.c_str(), done, total_, s);
  std::fflush(stderr);
}
void Progress::Finish() {
  if (!enabled_ || finished_) return;
  finished_ = true;
  std::fprintf(stderr, "\r\033[K");
  std::fflush(stderr);
}

RunContext::RunContext(const Scenario& sc, const PluginRegistry& reg, const RunOptions& opt, std::string d)
    : scenario(sc), registry(reg), options(opt), dir(std::move(d)), summary(nlohmann::json::object()),
      timing(nlohmann::json::object()) {
  log_.open(Path("run.log"), std::ios::app);
}

std::string RunContext::Path(const std::string& relative) const {
  const fs::path p = fs::path(dir) / relative;
  MakeDirectories(p.parent_path().string());
  return p.string();
}

void RunContext::Log(const std::string& line) {
  std::lock_guard<std::mutex> lock(log_mu_);
  const std::time_t now = std::time(nullptr);
  char stamp[32];
  std::strftime(stamp, sizeof(stamp), "%H:%M:%S", std::gmtime(&now));
  log_ << stamp << "  " << line << std::endl;
  if (!options.quiet) std::cerr << line << std::endl;
}

bool RunContext::progress_enabled() const { return !options.quiet; }
int RunContext::jobs() const { return ResolveJobs(options.jobs); }

std::unique_ptr<Plant> RunContext::MakePlant() const {
  return registry.Create<Plant>(scenario.plugin_name("plant"), scenario.plugin_options("plant"));
}

std::string Num(double v, int significant) {
  char buf[64];
  std::snprintf(buf, sizeof(buf), "%.*g", significant, v);
  return buf;
}

nlohmann::json ToJson(const Eigen::VectorXd& v) {
  nlohmann::json j = nlohmann::json::array();
  for (Eigen::Index i = 0; i < v.size(); ++i) j.push_back(v[i]);
  return j;
}

}  // namespace internal

namespace {
std::string DefaultRunId(std::int64_t seed) {
  const std::time_t now = std::time(nullptr);
  char buf[32];
  std::strftime(buf, sizeof(buf), "%Y%m%dT%H%M%SZ", std::gmtime(&now));
  return std::string(buf) + "-s" + std::to_string(seed);
}

/// Creates results/<name>/<id> with mkdir, which fails if it exists: a run never reuses a folder.
std::string CreateRunDir(const std::string& root, const std::string& name, const std::string& id) {
  const fs::path parent = fs::path(root) / name;
  MakeDirectories(parent.string());
  for (int n = 1; n < 10000; ++n) {
    const std::string candidate = (parent / (n == 1 ? id : id + "-" + std::to_string(n))).string();
    if (::mkdir(candidate.c_str(), 0755) == 0) return candidate;
    if (errno != EEXIST) throw std::runtime_error("cannot create run folder " + candidate + ": " + std::strerror(errno));
  }
  throw std::runtime_error("cannot find a free run folder name under " + parent.string());
}
}  // namespace

namespace {
void Validate(const Scenario& scenario, const PluginRegistry& registry, std::optional<Dataset>* loaded,
              std::optional<LstmModelFile>* model) {
  // The plant must be constructible from its options (plugins check cross-option constraints).
  try {
    registry.Create<Plant>(scenario.plugin_name("plant"), scenario.plugin_options("plant"));
  } catch (const InputError& e) {
    throw InputError(scenario.Location("plant.name") + ": 'plant.options': " + e.what());
  }
  if (scenario.HasStage("dataset")) internal::ValidateDatasetStage(scenario, registry, loaded);
  if (scenario.HasStage("identification")) internal::ValidateIdentificationStage(scenario, registry, model);
  if (scenario.HasStage("mismatch")) internal::ValidateMismatchStage(scenario, registry);
  if (scenario.HasStage("control")) internal::ValidateControlStage(scenario, registry, *model);
}
}  // namespace

void ValidateScenarioForRun(const Scenario& scenario, const PluginRegistry& registry) {
  std::optional<Dataset> loaded;
  std::optional<LstmModelFile> model;
  Validate(scenario, registry, &loaded, &model);
}

RunOutcome RunScenario(const Scenario& scenario, const PluginRegistry& registry, const RunOptions& options) {
  std::optional<Dataset> loaded;
  std::optional<LstmModelFile> model;
  Validate(scenario, registry, &loaded, &model);
  RunOutcome outcome;
  if (!options.run_id.empty() && (options.run_id.find('/') != std::string::npos || options.run_id[0] == '.')) {
    throw InputError("--run-id '" + options.run_id + "' must be a plain folder name");
  }
  const std::string id = options.run_id.empty() ? DefaultRunId(scenario.seed()) : options.run_id;
  if (!options.run_dir.empty()) {
    MakeDirectories(fs::path(options.run_dir).parent_path().string());
    if (::mkdir(options.run_dir.c_str(), 0755) != 0) {
      throw std::runtime_error("cannot create run folder " + options.run_dir + ": " + std::strerror(errno));
    }
    outcome.run_dir = options.run_dir;
  } else {
    outcome.run_dir = CreateRunDir(options.results_root, scenario.name(), id);
  }
  RunContext ctx(scenario, registry, options, outcome.run_dir);
  ctx.dataset = std::move(loaded);
  ctx.model = std::move(model);
  const auto t0 = std::chrono::steady_clock::now();
  try {
    WriteFileAtomic(ctx.Path("scenario.yaml"), scenario.AsRunYaml());
    ctx.Log("issmpc " ISSMPC_VERSION_STRING ": running '" + scenario.name() + "' from " + scenario.path() + " into " +
            outcome.run_dir);
    ctx.summary["scenario"] = scenario.name();
    ctx.summary["description"] = scenario.values().GetString("description");
    ctx.summary["seed"] = scenario.seed();
    ctx.summary["issmpc_version"] = ISSMPC_VERSION_STRING;
    ctx.summary["stages"] = scenario.values().GetStringList("stages");
    if (scenario.HasStage("dataset")) internal::RunDatasetStage(ctx);
    if (scenario.HasStage("identification")) internal::RunIdentificationStage(ctx);
    if (scenario.HasStage("mismatch")) internal::RunMismatchStage(ctx);
    if (scenario.HasStage("control")) internal::RunControlStage(ctx);

    ctx.timing["total_s"] = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    nlohmann::json summary = ctx.summary;
    summary["run_id"] = fs::path(outcome.run_dir).filename().string();
    summary["timing"] = ctx.timing;
    // summary.json is written last: its presence marks a complete run.
    WriteFileAtomic(ctx.Path("summary.json"), summary.dump(2) + "\n");
    ctx.Log("done in " + internal::Num(ctx.timing["total_s"].get<double>(), 3) + " s: " + outcome.run_dir +
            "/summary.json");
    outcome.status = RunStatus::kSucceeded;
    outcome.message = "results in " + outcome.run_dir;
  } catch (const InputError&) {
    throw;
  } catch (const std::exception& e) {
    ctx.Log(std::string("run failed: ") + e.what());
    outcome.status = RunStatus::kFailed;
    outcome.message = e.what();
  }
  return outcome;
}

}  // namespace issmpc
