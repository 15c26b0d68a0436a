// The information and single-plant subcommands: plugins, schema, certify, steady-state, simulate.
#include <cstdio>
#include <iostream>
#include <map>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "commands.h"
#include "issmpc/error.h"
#include "issmpc/model_file.h"
#include "issmpc/plant.h"
#include "issmpc/scenario.h"
#include "issmpc/signal_io.h"
#include "issmpc/simulation.h"
#include "issmpc/text.h"
#include "issmpc/version.h"

namespace issmpc_cli {
using issmpc::InputError;

issmpc::PluginRegistry& Registry() {
  static issmpc::PluginRegistry* reg = [] {
    auto* r = new issmpc::PluginRegistry();
    r->LoadDefault();
    // Once per process (sweep cases are forked from it): the search path's problems, then the
    // modules refused. Both are warnings; a plugin that is then missing is an error where it is used.
    for (const auto& w : r->warnings()) std::cerr << "issmpc: warning: " << w << "\n";
    for (const auto& e : r->load_errors()) std::cerr << "issmpc: warning: " << e << "\n";
    return r;
  }();
  return *reg;
}

issmpc::Options PluginOptionsFromFlags(const issmpc::PluginDescriptor& plugin, const std::vector<std::string>& flags,
                                       const std::string& flag_name) {
  std::map<std::string, issmpc::RawValue> raw;
  for (const std::string& s : flags) {
    const auto eq = s.find('=');
    if (eq == std::string::npos || eq == 0) throw InputError(flag_name + " " + s + ": expected option=value");
    issmpc::RawValue r;
    r.text = s.substr(eq + 1);
    r.location = flag_name + " " + s;
    raw[s.substr(0, eq)] = r;
  }
  return issmpc::ParseOptions(plugin.options, raw,
                              std::string(issmpc::ToString(plugin.category)) + "(" + plugin.name + ")");
}

namespace {

std::unique_ptr<issmpc::Plant> MakePlant(const std::string& name, const std::vector<std::string>& kv) {
  return Registry().Create<issmpc::Plant>(
      name, PluginOptionsFromFlags(Registry().Descriptor(issmpc::PluginCategory::kPlant, name), kv, "--option"));
}

/// `issmpc plugins --json`: the plugins by category, then what the loader searched and loaded.
nlohmann::json PluginsJson(const issmpc::PluginRegistry& reg) {
  nlohmann::json j = nlohmann::json::object();
  for (auto cat : issmpc::AllPluginCategories()) j[issmpc::ToString(cat)] = nlohmann::json::array();
  for (const auto& d : reg.List()) {
    nlohmann::json opts = nlohmann::json::array();
    for (const auto& o : d.options) {
      opts.push_back({{"name", o.name},
                      {"type", issmpc::ToString(o.type)},
                      {"default", issmpc::FormatOptionValue(o.default_value)},
                      {"allowed", o.AllowedText()},
                      {"doc", o.doc}});
    }
    j[issmpc::ToString(d.category)].push_back(
        {{"name", d.name}, {"description", d.description}, {"module", d.module_path}, {"options", opts}});
  }
  j["load_errors"] = reg.load_errors();
  j["warnings"] = reg.warnings();
  nlohmann::json folders = nlohmann::json::array();
  for (const auto& f : reg.search_path()) {
    folders.push_back({{"folder", f.folder}, {"origin", f.origin}, {"modules", f.modules}, {"problem", f.problem}});
  }
  j["search_path"] = folders;
  nlohmann::json modules = nlohmann::json::array();
  for (const auto& m : reg.modules()) {
    modules.push_back({{"path", m.path},
                       {"framework_version", m.framework_version},
                       {"plugin_abi_fingerprint", m.abi_fingerprint},
                       {"status", m.loaded ? "loaded" : "refused"},
                       {"reason", m.reason},
                       {"plugins", m.plugins}});
  }
  j["modules"] = modules;
  j["framework"] = {{"version", ISSMPC_VERSION_STRING}, {"plugin_abi_fingerprint", ISSMPC_PLUGIN_ABI}};
  return j;
}

/// The text form's tail: the folders searched (with their problems) and every module tried.
void PrintSearchReport(const issmpc::PluginRegistry& reg) {
  std::cout << "plugin folders searched:\n";
  if (reg.search_path().empty()) std::cout << "  (none)\n";
  for (const auto& f : reg.search_path()) {
    std::cout << "  " << f.folder << (f.origin.empty() ? "" : " (" + f.origin + ")") << ": "
              << (f.problem.empty() ? std::to_string(f.modules) + " module(s)" : "warning: " + f.problem) << "\n";
  }
  std::cout << "modules (framework " ISSMPC_VERSION_STRING ", plugin ABI " ISSMPC_PLUGIN_ABI "):\n";
  if (reg.modules().empty()) std::cout << "  (none)\n";
  for (const auto& m : reg.modules()) {
    const std::string version = m.framework_version.empty() ? "?" : m.framework_version;
    const std::string abi = m.abi_fingerprint.empty() ? "?" : m.abi_fingerprint;
    std::cout << "  " << (m.loaded ? "loaded " : "refused") << " " << m.path << "  issmpc " << version << ", ABI "
              << abi << "\n";
    if (!m.loaded) std::cout << "          " << m.reason << "\n";
  }
}

int CmdPlugins(bool json) {
  auto& reg = Registry();
  if (json) {
    std::cout << PluginsJson(reg).dump(2) << "\n";
    return kExitOk;
  }
  const auto list = reg.List();
  for (auto cat : issmpc::AllPluginCategories()) {
    std::cout << issmpc::ToString(cat) << ":\n";
    bool any = false;
    for (const auto& d : list) {
      if (d.category != cat) continue;
      any = true;
      std::printf("  %-16s %s\n", d.name.c_str(), d.description.c_str());
    }
    if (!any) std::cout << "  (none loaded)\n";
  }
  PrintSearchReport(reg);
  return kExitOk;
}

namespace {
// A table cell: a '|' inside the text would end the cell, so it is escaped.
std::string MarkdownCell(const std::string& text) {
  std::string out;
  for (char c : text) {
    if (c == '|') out += '\\';
    out += c;
  }
  return out;
}
}  // namespace

int CmdSchema(bool markdown) {
  const auto& s = issmpc::GetScenarioSchema();
  if (markdown) {
    std::cout << "| key | type | default | allowed | meaning |\n|---|---|---|---|---|\n";
    for (const auto& k : s.keys) {
      std::cout << "| `" << k.name << "` | " << issmpc::ToString(k.type) << " | `"
                << issmpc::FormatOptionValue(k.default_value) << "` | " << MarkdownCell(k.AllowedText()) << " | "
                << MarkdownCell(k.doc) << " |\n";
    }
    for (const auto& ps : s.plugin_sections) {
      std::cout << "| `" << ps.section << ".options` | mapping | `{}` | the options of the chosen "
                << issmpc::ToString(ps.category) << " plugin (`issmpc plugins --json`) | plugin-specific settings |\n";
    }
    for (const auto& set : s.plugin_sets) {
      std::cout << "| `" << set.section << ".<plugin>` | mapping | `{}` | a mapping of loaded "
                << issmpc::ToString(set.category) << " plugin names to their options (`issmpc plugins --json`) | "
                << MarkdownCell(set.doc) << " |\n";
    }
    return kExitOk;
  }
  for (const auto& k : s.keys) {
    std::printf("%-34s %-16s default %-12s %s\n", k.name.c_str(), issmpc::ToString(k.type),
                issmpc::FormatOptionValue(k.default_value).c_str(), k.doc.c_str());
  }
  for (const auto& set : s.plugin_sets) {
    std::printf("%-34s %-16s default %-12s %s\n", (set.section + ".<plugin>").c_str(), "mapping", "{}",
                set.doc.c_str());
  }
  return kExitOk;
}

int CmdSteadyState(const std::string& plant_name, const std::vector<double>& input, bool json,
                   const std::vector<std::string>& kv) {
  auto plant = MakePlant(plant_name, kv);
  if (static_cast<int>(input.size()) != plant->num_inputs()) {
    throw InputError("--input: plant '" + plant_name + "' takes " + std::to_string(plant->num_inputs()) +
                     " input(s), got " + std::to_string(input.size()));
  }
  const Eigen::VectorXd u = Eigen::Map<const Eigen::VectorXd>(input.data(), static_cast<Eigen::Index>(input.size()));
  Eigen::VectorXd x;
  const issmpc::PlantResult r = plant->SteadyState(u, &x);
  if (!r.ok()) throw InputError("--input: " + r.message);
  const Eigen::VectorXd y = plant->OutputAt(x);
  const auto& info = plant->info();
  if (json) {
    nlohmann::json j;
    j["plant"] = plant_name;
    for (int i = 0; i < u.size(); ++i) j["input"][info.input_names[i]] = u[i];
    for (int i = 0; i < x.size(); ++i) j["state"][info.state_names[i]] = x[i];
    for (int i = 0; i < y.size(); ++i) j["output"][info.output_names[i]] = y[i];
    std::cout << j.dump(2) << "\n";
  } else {
    std::cout << "steady state of " << plant_name << " for " << plant->DescribeInput(u) << ":\n";
    for (int i = 0; i < x.size(); ++i) std::printf("  %-8s %.6g\n", info.state_names[i].c_str(), x[i]);
    for (int i = 0; i < y.size(); ++i) std::printf("  %-8s %.4f\n", info.output_names[i].c_str(), y[i]);
  }
  return kExitOk;
}

/// The recorded inputs of `issmpc simulate`, T × n_u: one signal per input, named by `vars` (one per
/// input) or, when none is given, the first signal (one input) or the plant's input names.
Eigen::MatrixXd ReadInputs(const issmpc::Plant& plant, const std::string& plant_name, const std::string& input_file,
                           std::vector<std::string> vars) {
  const int n = plant.num_inputs();
  const std::vector<std::string>& names = plant.info().input_names;
  if (vars.empty()) vars = n == 1 ? std::vector<std::string>{""} : names;
  if (static_cast<int>(vars.size()) != n) {
    throw InputError("--var is given " + std::to_string(vars.size()) + " time(s), but plant '" + plant_name + "' has " +
                     std::to_string(n) + " input(s) (" + issmpc::Join(names) +
                     "): give one --var per input, in that order, or none to read the signals of those names");
  }
  Eigen::MatrixXd u;
  for (int j = 0; j < n; ++j) {
    const Eigen::VectorXd signal = issmpc::ReadSignal(input_file, vars[static_cast<std::size_t>(j)]);
    if (j == 0) u.resize(signal.size(), n);
    if (signal.size() != u.rows()) {
      throw InputError(input_file + ": the input signals differ in length ('" + vars[0] + "' has " +
                       std::to_string(u.rows()) + " samples, '" + vars[static_cast<std::size_t>(j)] + "' " +
                       std::to_string(signal.size()) + ")");
    }
    u.col(j) = signal;
  }
  return u;
}

int CmdSimulate(const std::string& plant_name, const std::string& input_file, const std::vector<std::string>& vars,
                double sample_time_s, const std::string& out, const std::vector<std::string>& kv) {
  auto plant = MakePlant(plant_name, kv);
  if (!(sample_time_s > 0.0)) throw InputError("--sample-time must be > 0 s");
  const Eigen::MatrixXd u = ReadInputs(*plant, plant_name, input_file, vars);
  Eigen::VectorXd x0;
  issmpc::PlantResult r = plant->SteadyState(u.row(0).transpose(), &x0);
  if (!r.ok()) throw InputError(input_file + ": the first sample has no steady state: " + r.message);
  plant->Reset(x0, 0.0);
  const issmpc::SampledRun run = issmpc::SimulateSampled(*plant, u, sample_time_s);
  const int n = run.samples_completed;
  const auto nu = u.cols();
  Eigen::MatrixXd table(n, 1 + nu + plant->num_outputs());
  for (int k = 0; k < n; ++k) {
    table(k, 0) = k * sample_time_s;
    table.row(k).segment(1, nu) = u.row(k);
    table.row(k).tail(plant->num_outputs()) = run.y_clean.row(k);
  }
  std::vector<std::string> cols = {"t_s"};
  for (const auto& i : plant->info().input_names) cols.push_back(i);
  for (const auto& o : plant->info().output_names) cols.push_back(o);
  if (!run.result.ok()) {
    const std::string partial = out + ".incomplete.csv";
    issmpc::WriteCsv(partial, cols, table);
    std::cerr << "issmpc: simulation failed: " << run.result.message << "\n  the " << n
              << " samples before the failure are in " << partial << "\n";
    return kExitFailed;
  }
  issmpc::WriteCsv(out, cols, table);
  std::cerr << "wrote " << n << " samples to " << out << "\n";
  return kExitOk;
}

/// `issmpc certify`: the class-independent verdicts and residuals and the class's figures (JSON), or
/// the class's own report (the LSTM: Props. 1–2 in full) and otherwise its figures and residuals.
int CmdCertify(const std::string& path, bool json) {
  const issmpc::ModelFile f = issmpc::LoadAnyModelFile(path, Registry());
  const std::string lacks = f.model->Lacks(issmpc::ModelCapability::kCertificate, "issmpc certify");
  if (!lacks.empty()) throw issmpc::InputError(path + ": " + lacks);
  const issmpc::ModelCertificate c = f.model->Certify(1.0);
  nlohmann::json figures = nlohmann::json::parse(c.json);
  if (json) {
    figures["class"] = f.model_class;
    std::cout << figures.dump(2) << "\n";
    return kExitOk;
  }
  std::string layers;
  for (int n : f.model->shape().layers) layers += (layers.empty() ? "" : ", ") + std::to_string(n);
  std::printf("certificate of %s (class %s, layers [%s], n_u = %d, n_y = %d, u_max = %g)\n", path.c_str(),
              f.model_class.c_str(), layers.c_str(), f.model->nu(), f.model->ny(), c.u_max);
  if (!c.report.empty()) {
    std::fputs(c.report.c_str(), stdout);
  } else {
    std::printf("  figures:\n");
    for (const auto& [key, value] : figures.items()) std::printf("    %-22s %s\n", key.c_str(), value.dump().c_str());
    std::printf("  residuals (< 0: the condition holds):");
    for (Eigen::Index i = 0; i < c.residuals.size(); ++i) {
      std::printf("  %s = %+.4g", c.residual_names[static_cast<std::size_t>(i)].c_str(), c.residuals[i]);
    }
    std::printf("\n");
  }
  std::printf("  ISS: %s   dISS: %s\n", c.iss ? "certified" : "not certified",
              c.delta_iss ? "certified" : "not certified");
  return kExitOk;
}

}  // namespace

Subcommand AddPlugins(CLI::App& app) {
  auto json = std::make_shared<bool>(false);
  auto* sub = app.add_subcommand("plugins", "List the loaded plugins by category");
  sub->add_flag("--json", *json, "Machine-readable output, with every plugin option");
  return {sub, [json] { return CmdPlugins(*json); }};
}

Subcommand AddSchema(CLI::App& app) {
  auto markdown = std::make_shared<bool>(false);
  auto* sub = app.add_subcommand("schema", "Print every scenario key with its type, default and meaning");
  sub->add_flag("--markdown", *markdown, "As a markdown table");
  return {sub, [markdown] { return CmdSchema(*markdown); }};
}

Subcommand AddCertify(CLI::App& app) {
  struct Args {
    std::string model_path;
    bool json = false;
  };
  auto a = std::make_shared<Args>();
  auto* sub =
      app.add_subcommand("certify", "Print the ISS / deltaISS certificate of a model file (the LSTM: Props. 1-2)");
  sub->add_option("model", a->model_path, "Model file (issmpc-model or issmpc-lstm JSON, any model class)")->required();
  sub->add_flag("--json", a->json, "JSON output");
  return {sub, [a] { return CmdCertify(a->model_path, a->json); }};
}

Subcommand AddSteadyState(CLI::App& app) {
  struct Args {
    std::string plant_name = "ph_reactor";
    std::vector<double> input;
    std::vector<std::string> plant_opts;
    bool json = false;
  };
  auto a = std::make_shared<Args>();
  auto* sub = app.add_subcommand("steady-state", "Print a plant's steady state and output for a constant input");
  sub->add_option("--plant", a->plant_name, "Plant plugin")->capture_default_str();
  sub->add_option("--input", a->input, "Constant input value(s), physical units")->required();
  sub->add_option("--option", a->plant_opts, "Plant option key=value (repeatable)");
  sub->add_flag("--json", a->json, "JSON output");
  return {sub, [a] { return CmdSteadyState(a->plant_name, a->input, a->json, a->plant_opts); }};
}

Subcommand AddSimulate(CLI::App& app) {
  struct Args {
    std::string plant_name = "ph_reactor", input_file, out;
    std::vector<std::string> vars;
    double sample_time_s = 10.0;
    std::vector<std::string> plant_opts;
  };
  auto a = std::make_shared<Args>();
  auto* sub = app.add_subcommand("simulate",
                                 "Replay a recorded input through a plant from the steady state of its first sample");
  sub->add_option("--plant", a->plant_name, "Plant plugin")->capture_default_str();
  sub->add_option("--input", a->input_file, "Input signal: a .csv file or a .mat file")->required();
  sub->add_option("--var", a->vars,
                  "Variable (.mat) or column (.csv) of the input, once per input in the plant's order (default: the "
                  "first signal for one input, the signals named as the plant's inputs for several)");
  sub->add_option("--sample-time", a->sample_time_s, "Sampling time in seconds")->capture_default_str();
  sub->add_option("--out", a->out, "Output CSV: t_s, the inputs, the plant's outputs")->required();
  sub->add_option("--option", a->plant_opts, "Plant option key=value (repeatable)");
  return {sub,
          [a] { return CmdSimulate(a->plant_name, a->input_file, a->vars, a->sample_time_s, a->out, a->plant_opts); }};
}

}  // namespace issmpc_cli
