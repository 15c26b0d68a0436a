// What the stages of one run share (run_context.h): the run folder, its log, the summary.
#include "run_context.h"

#include <cstdio>
#include <ctime>
#include <filesystem>
#include <iostream>

#include "issmpc/error.h"
#include "issmpc/files.h"
#include "issmpc/parallel.h"

namespace issmpc {
namespace fs = std::filesystem;

namespace internal {

RunContext::RunContext(const Scenario& sc, const PluginRegistry& reg, const RunOptions& opt, std::string d)
    : scenario(sc),
      registry(reg),
      options(opt),
      dir(std::move(d)),
      summary(nlohmann::json::object()),
      timing(nlohmann::json::object()) {
  log_.open(Path("run.log"), std::ios::app);
}

std::string RunContext::Path(const std::string& relative) const {
  const fs::path p = fs::path(dir) / relative;
  MakeDirectories(p.parent_path().string());
  return p.string();
}

void RunContext::DrawFigure(const Figure& figure, const std::string& stem) const {
  const FigureOutput output = scenario.figure_output();
  if (!output.enabled) return;
  RenderFigure(figure, Path("figures/" + stem + ".png"), output);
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

std::string WrittenKey(const Scenario& sc, const std::vector<std::string>& keys) {
  for (const auto& k : keys) {
    if (sc.Location(k) != sc.path()) return k;
  }
  return keys.front();
}

void CheckDerivedCount(const Scenario& sc, const std::vector<std::string>& keys, long double count, long double limit,
                       const std::string& what, const std::string& terms, const std::string& why) {
  if (count <= limit) return;     // also false for NaN: a NaN count is refused too
  auto num = [](long double v) {  // %.4Lg: a count beyond the range of double still prints
    char buf[64];
    std::snprintf(buf, sizeof(buf), "%.4Lg", v);
    return std::string(buf);
  };
  sc.Fail(WrittenKey(sc, keys), "gives " + num(count) + " " + what + " (" + terms + "), above the limit of " +
                                    num(limit) + " " + what + " " + why);
}

void CheckSampleTime(const Scenario& sc, const Plant& plant) {
  const double ts = sc.values().GetDouble("plant.sample_time_s");
  const PlantInfo& info = plant.info();
  if (ts >= info.min_sample_time_s) return;
  sc.Fail("plant.sample_time_s",
          "= " + Num(ts) + " s is shorter than the " + Num(info.min_sample_time_s) + " s plant '" +
              sc.plugin_name("plant") + "' can be advanced by" +
              (info.min_sample_time_reason.empty() ? "" : " (" + info.min_sample_time_reason + ")"));
}

nlohmann::json ToJson(const Eigen::VectorXd& v) {
  nlohmann::json j = nlohmann::json::array();
  for (Eigen::Index i = 0; i < v.size(); ++i) j.push_back(v[i]);
  return j;
}

std::unique_ptr<RecurrentModel> ModelForChecks(const Scenario& sc, const PluginRegistry& registry,
                                               const std::optional<ModelFile>& loaded) {
  if (loaded) return loaded->model->Clone();
  const auto& v = sc.values();
  auto m = registry.CreateWithDefaults<RecurrentModel>(v.GetString("identification.model"));
  std::vector<int> layers = LayersFrom(sc);
  if (layers.empty()) layers = {static_cast<int>(v.GetInt("identification.nx"))};
  m->Initialize(ModelShape{1, 1, layers}, 0);
  return m;
}

void RequireCapability(const Scenario& sc, const std::string& key, const RecurrentModel& model,
                       ModelCapability capability, const std::string& needed_for) {
  const std::string lacks = model.Lacks(capability, needed_for);
  if (!lacks.empty()) sc.Fail(key, lacks);
}

}  // namespace internal

}  // namespace issmpc
