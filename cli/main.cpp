// issmpc: the command-line front end. Exit status: 0 success, 1 a run or computation failed,
// 2 bad input (scenario, file, option or command line), with one message saying what and where.
#include <CLI/CLI.hpp>
#include <cstdio>
#include <iostream>
#include <map>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "issmpc/certificate.h"
#include "issmpc/error.h"
#include "issmpc/lstm_io.h"
#include "issmpc/plant.h"
#include "issmpc/plugin.h"
#include "issmpc/runner.h"
#include "issmpc/scenario.h"
#include "issmpc/signal_io.h"
#include "issmpc/simulation.h"
#include "issmpc/sweep.h"
#include "issmpc/version.h"

namespace {
using issmpc::InputError;

constexpr int kExitOk = 0;
constexpr int kExitFailed = 1;
constexpr int kExitBadInput = 2;

/// Registry with every module of the default search path; module problems are printed as warnings.
issmpc::PluginRegistry& Registry() {
  static issmpc::PluginRegistry* reg = [] {
    auto* r = new issmpc::PluginRegistry();
    r->LoadDefault();
    for (const auto& e : r->load_errors()) std::cerr << "issmpc: warning: " << e << "\n";
    return r;
  }();
  return *reg;
}

/// Plugin options from repeated --option key=value.
issmpc::Options PluginOptions(issmpc::PluginCategory cat, const std::string& name, const std::vector<std::string>& kv) {
  const auto& d = Registry().Descriptor(cat, name);
  std::map<std::string, issmpc::RawValue> raw;
  for (const auto& s : kv) {
    const auto eq = s.find('=');
    if (eq == std::string::npos || eq == 0) throw InputError("--option " + s + ": expected key=value");
    issmpc::RawValue r;
    r.text = s.substr(eq + 1);
    r.location = "--option " + s;
    raw[s.substr(0, eq)] = r;
  }
  return issmpc::ParseOptions(d.options, raw, std::string(issmpc::ToString(cat)) + "(" + name + ")");
}

std::unique_ptr<issmpc::Plant> MakePlant(const std::string& name, const std::vector<std::string>& kv) {
  return Registry().Create<issmpc::Plant>(name, PluginOptions(issmpc::PluginCategory::kPlant, name, kv));
}

int CmdPlugins(bool json) {
  auto& reg = Registry();
  const auto list = reg.List();
  if (json) {
    nlohmann::json j = nlohmann::json::object();
    for (auto cat : issmpc::AllPluginCategories()) j[issmpc::ToString(cat)] = nlohmann::json::array();
    for (const auto& d : list) {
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
    j["framework"] = {{"version", ISSMPC_VERSION_STRING}, {"plugin_abi_fingerprint", ISSMPC_PLUGIN_ABI}};
    std::cout << j.dump(2) << "\n";
    return kExitOk;
  }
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
  return kExitOk;
}

int CmdSchema(bool markdown) {
  const auto& s = issmpc::GetScenarioSchema();
  if (markdown) {
    std::cout << "| key | type | default | allowed | meaning |\n|---|---|---|---|---|\n";
    for (const auto& k : s.keys) {
      std::cout << "| `" << k.name << "` | " << issmpc::ToString(k.type) << " | `"
                << issmpc::FormatOptionValue(k.default_value) << "` | " << k.AllowedText() << " | " << k.doc << " |\n";
    }
    for (const auto& ps : s.plugin_sections) {
      std::cout << "| `" << ps.section << ".options` | mapping | `{}` | the options of the chosen "
                << issmpc::ToString(ps.category) << " plugin (`issmpc plugins --json`) | plugin-specific settings |\n";
    }
    for (const auto& set : s.plugin_sets) {
      std::cout << "| `" << set.section << ".<plugin>` | mapping | `{}` | a mapping of loaded "
                << issmpc::ToString(set.category) << " plugin names to their options (`issmpc plugins --json`) | "
                << set.doc << " |\n";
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

int CmdSimulate(const std::string& plant_name, const std::string& input_file, const std::string& var,
                double sample_time_s, const std::string& out, const std::vector<std::string>& kv) {
  auto plant = MakePlant(plant_name, kv);
  if (plant->num_inputs() != 1) {
    throw InputError("simulate replays one input signal; plant '" + plant_name + "' has " +
                     std::to_string(plant->num_inputs()) + " inputs");
  }
  if (!(sample_time_s > 0.0)) throw InputError("--sample-time must be > 0 s");
  const Eigen::VectorXd u = issmpc::ReadSignal(input_file, var);
  Eigen::VectorXd x0;
  issmpc::PlantResult r = plant->SteadyState(u.head(1), &x0);
  if (!r.ok()) throw InputError(input_file + ": the first sample has no steady state: " + r.message);
  plant->Reset(x0, 0.0);
  const issmpc::SampledRun run = issmpc::SimulateSampled(*plant, u, sample_time_s);
  const int n = run.samples_completed;
  Eigen::MatrixXd table(n, 2 + plant->num_outputs());
  for (int k = 0; k < n; ++k) {
    table(k, 0) = k * sample_time_s;
    table(k, 1) = u[k];
    table.row(k).tail(plant->num_outputs()) = run.y_clean.row(k);
  }
  std::vector<std::string> cols = {"t_s", plant->info().input_names[0]};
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

/// `issmpc runs`: the run and sweep folders under a results root with their state; --clean removes
/// the unfinished ones (killed or crashed), never complete, failed, running or unmerged ones.
int CmdRuns(const std::string& root, bool clean, bool dry_run, bool json) {
  if (dry_run && !clean) throw InputError("--dry-run goes with --clean (it shows what --clean would remove)");
  const std::vector<issmpc::RunFolder> list = clean ? issmpc::CleanRuns(root, dry_run) : issmpc::ListRuns(root);
  if (json) {
    nlohmann::json j = nlohmann::json::array();
    for (const auto& f : list) {
      j.push_back({{"dir", f.dir}, {"kind", f.kind}, {"state", issmpc::ToString(f.state)}, {"detail", f.detail}});
    }
    std::cout << j.dump(2) << "\n";
    return kExitOk;
  }
  if (clean) {
    for (const auto& f : list) {
      std::cout << (dry_run ? "would remove " : "removed ") << f.kind << " " << f.dir << "  (" << f.detail << ")\n";
    }
    std::cerr << "issmpc: runs: " << list.size() << " unfinished folder(s) " << (dry_run ? "would be " : "")
              << "removed under " << root << "\n";
    return kExitOk;
  }
  std::map<std::string, int> counts;
  for (const auto& f : list) {
    ++counts[issmpc::ToString(f.state)];
    std::printf("%-10s  %-5s  %s%s%s\n", issmpc::ToString(f.state), f.kind.c_str(), f.dir.c_str(),
                f.detail.empty() ? "" : "  ", f.detail.c_str());
  }
  std::string line;
  for (const auto& [state, n] : counts) line += (line.empty() ? "" : ", ") + std::to_string(n) + " " + state;
  std::cerr << "issmpc: runs: " << list.size() << " folder(s) under " << root << (line.empty() ? "" : ": " + line)
            << "\n";
  return kExitOk;
}

int CmdCertify(const std::string& path, bool json) {
  const issmpc::LstmModelFile f = issmpc::LoadModelFile(path);
  const issmpc::LstmCertificate c = issmpc::Certify(f.model, 1.0);
  if (json) {
    std::cout << issmpc::CertificateJson(c) << "\n";
    return kExitOk;
  }
  const auto& b = c.bounds;
  std::printf("certificate of %s (n_x = %d, n_u = %d, n_y = %d, u_max = %g)\n", path.c_str(), f.model.nx(),
              f.model.nu(), f.model.ny(), c.u_max);
  std::printf("  bounds (eqs. model:bound:*, ERRATA 7):\n");
  std::printf("    sigma_g^f = %.4f   sigma_g^i = %.4f   sigma_g^o = %.4f   sigma_c^c = %.4f   sigma_c^x = %.4f\n",
              b.sigma_g_f, b.sigma_g_i, b.sigma_g_o, b.sigma_c_c, c.sigma_c_x);
  std::printf("    ||U_f|| = %.4f   ||U_i|| = %.4f   ||U_o|| = %.4f   ||U_c|| = %.4f\n", b.norm_U_f, b.norm_U_i,
              b.norm_U_o, b.norm_U_c);
  std::printf("    invariant set of x: |x_j| <= %.4f\n", c.x_bound);
  std::printf("  ISS (Thm 1, Prop 1):  A = [[%.4f, %.4f], [%.4f, %.4f]]  rho(A) = %.4f  residual %+.4f  -> %s\n",
              c.A(0, 0), c.A(0, 1), c.A(1, 0), c.A(1, 1), c.rho_A, c.iss_residual, c.iss ? "ISS" : "not certified");
  std::printf("  dISS (Thm 2, Prop 2): alpha = %.4f  A_delta = [[%.4f, %.4f], [%.4f, %.4f]]  rho(A_delta) = %.4f\n",
              c.alpha, c.A_delta(0, 0), c.A_delta(0, 1), c.A_delta(1, 0), c.A_delta(1, 1), c.rho_A_delta);
  std::printf("                        r1 = %+.4f  r2 = %+.4f  -> %s\n", c.r1, c.r2,
              c.delta_iss ? "deltaISS (and so ISS, Corollary 1)" : "not certified");
  return kExitOk;
}

// The whole command line, run by main() below.
int RunCli(int argc, char** argv) {
  CLI::App app{"issmpc " ISSMPC_VERSION_STRING
               ": learning-based MPC with stability-certified LSTM networks (Terzi, Bonassi, Farina, Scattolini)"};
  app.require_subcommand(1);
  app.set_version_flag("--version", ISSMPC_VERSION_STRING);

  bool json = false;
  auto* plugins = app.add_subcommand("plugins", "List the loaded plugins by category");
  plugins->add_flag("--json", json, "Machine-readable output, with every plugin option");

  bool markdown = false;
  auto* schema = app.add_subcommand("schema", "Print every scenario key with its type, default and meaning");
  schema->add_flag("--markdown", markdown, "As a markdown table");

  std::string scenario_path;
  std::vector<std::string> sets;
  issmpc::RunOptions run_opts;
  auto* run = app.add_subcommand(
      "run",
      "Run a scenario; results go to <results>/<scenario name>/<run id>/. summary.json is written last and marks a "
      "complete run; failure.json a run that failed; while it works the folder holds RUNNING (see `issmpc runs`)");
  run->add_option("scenario", scenario_path, "Scenario YAML file")->required();
  run->add_option("--set", sets, "Override a scenario key: key.path=value (repeatable)");
  run->add_option("--results", run_opts.results_root, "Results root folder")->capture_default_str();
  run->add_option("--run-id", run_opts.run_id, "Name of the run folder (default: UTC time and seed)");
  run->add_option("--jobs", run_opts.jobs, "Threads for independent work (0 = all cores)")->capture_default_str()
      ->check(CLI::Validator(
          [](std::string& v) {
            return v.find('-') == std::string::npos ? std::string()
                                                    : "'" + v + "' must be >= 0 (0 = all cores, n = n threads)";
          },
          "INT >= 0"));
  run->add_flag("--quiet", run_opts.quiet, "No progress or log on the terminal");
  std::string shard;
  run->add_option("--shard", shard,
                  "Sweeps: run only part I of N (the cases with index mod N = I-1), e.g. 2/3; needs --run-id, the "
                  "same for all shards; aggregate with `issmpc merge`");

  std::string runs_root = "results";
  bool runs_clean = false, runs_dry_run = false, runs_json = false;
  auto* runs = app.add_subcommand(
      "runs",
      "List the run and sweep folders under a results root with their state, or remove the unfinished ones.\n"
      "States: complete (summary.json; a sweep: sweep.json, its final aggregate), failed (failure.json: the run "
      "failed cleanly, with its message), running (its RUNNING marker is locked by a live process), unfinished "
      "(none of these: the process was killed or crashed), unmerged (a sharded sweep whose shards all finished; "
      "run `issmpc merge`), unknown (a marker of another host on a file system without locks)");
  runs->add_option("--results", runs_root, "Results root folder (or one scenario's folder in it)")
      ->capture_default_str();
  runs->add_flag("--clean", runs_clean,
                 "Remove the unfinished folders (never complete, failed, running, unmerged or unknown ones)");
  runs->add_flag("--dry-run", runs_dry_run, "With --clean: only list what would be removed");
  runs->add_flag("--json", runs_json, "Machine-readable output");

  std::vector<std::string> merge_dirs;
  std::string merge_out;
  bool merge_quiet = false;
  auto* merge = app.add_subcommand("merge", "Aggregate the cases of one or more sweep (shard) folders of one sweep");
  merge->add_option("dirs", merge_dirs, "Sweep folders (results/<name>/<sweep id>), e.g. one per shard")->required();
  merge->add_option("--out", merge_out, "Folder for sweep.json, aggregate*.csv/.md, figures/ (default: the first DIR)");
  merge->add_flag("--quiet", merge_quiet, "No summary line on the terminal");

  auto* validate = app.add_subcommand("validate", "Check a scenario and print it as it would run, defaults filled");
  validate->add_option("scenario", scenario_path, "Scenario YAML file")->required();
  validate->add_option("--set", sets, "Override a scenario key: key.path=value (repeatable)");

  std::string model_path;
  auto* certify = app.add_subcommand("certify", "Print the ISS / deltaISS certificate of a model file (Props. 1-2)");
  certify->add_option("model", model_path, "Model file (issmpc-lstm JSON)")->required();
  certify->add_flag("--json", json, "JSON output");

  std::string plant_name = "ph_reactor";
  std::vector<double> input;
  std::vector<std::string> plant_opts;
  auto* ss = app.add_subcommand("steady-state", "Print a plant's steady state and output for a constant input");
  ss->add_option("--plant", plant_name, "Plant plugin")->capture_default_str();
  ss->add_option("--input", input, "Constant input value(s), physical units")->required();
  ss->add_option("--option", plant_opts, "Plant option key=value (repeatable)");
  ss->add_flag("--json", json, "JSON output");

  std::string input_file, var, out;
  double sample_time_s = 10.0;
  auto* sim = app.add_subcommand("simulate",
                                 "Replay a recorded input through a plant from the steady state of its first sample");
  sim->add_option("--plant", plant_name, "Plant plugin")->capture_default_str();
  sim->add_option("--input", input_file, "Input signal: a .csv file or a .mat file")->required();
  sim->add_option("--var", var, "Variable (.mat) or column (.csv) of the input (default: the first)");
  sim->add_option("--sample-time", sample_time_s, "Sampling time in seconds")->capture_default_str();
  sim->add_option("--out", out, "Output CSV: t_s, the input, the plant's outputs")->required();
  sim->add_option("--option", plant_opts, "Plant option key=value (repeatable)");

  for (int i = 0; i < argc; ++i) run_opts.command += (i ? " " : "") + std::string(argv[i]);
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int code = app.exit(e);
    return code == 0 ? kExitOk : kExitBadInput;
  }

  try {
    if (*plugins) return CmdPlugins(json);
    if (*runs) return CmdRuns(runs_root, runs_clean, runs_dry_run, runs_json);
    if (*schema) return CmdSchema(markdown);
    if (*validate) {
      const issmpc::Scenario sc = issmpc::LoadScenario(scenario_path, sets, Registry());
      if (sc.has_sweep()) {
        const auto cases = issmpc::ExpandSweep(sc);
        issmpc::ValidateSweep(sc, cases, Registry());
        std::cout << sc.AsRunYaml() << "# sweep: " << cases.size() << " cases, every one valid\n";
        for (const auto& c : cases) std::cout << "#   " << c.id << "\n";
        return kExitOk;
      }
      issmpc::ValidateScenarioForRun(sc, Registry());
      std::cout << sc.AsRunYaml();
      return kExitOk;
    }
    if (*merge) {
      const issmpc::SweepOutcome o = issmpc::MergeSweeps(merge_dirs, merge_out, merge_quiet);
      if (!merge_quiet) std::cerr << "issmpc: merge: " << o.message << "\n";
      std::cout << o.sweep_dir << "\n";
      // Missing cases (a shard that did not run) leave an incomplete aggregate: say so in the status.
      return o.cases_missing > 0 || (o.cases_run > 0 && o.cases_failed == o.cases_run) ? kExitFailed : kExitOk;
    }
    if (*run) {
      const issmpc::Scenario sc = issmpc::LoadScenario(scenario_path, sets, Registry());
      if (sc.has_sweep()) {
        issmpc::SweepOptions so;
        so.results_root = run_opts.results_root;
        so.sweep_id = run_opts.run_id;
        so.jobs = run_opts.jobs;
        so.quiet = run_opts.quiet;
        so.command = run_opts.command;
        if (!shard.empty()) issmpc::ParseShard(shard, &so.shard_index, &so.shard_count);
        const issmpc::SweepOutcome o = issmpc::RunSweep(sc, Registry(), so);
        if (!run_opts.quiet) std::cerr << "issmpc: sweep: " << o.message << "\n";
        std::cout << o.sweep_dir << "\n";
        // Failed cases are results (recorded, aggregated); only a sweep in which nothing ran is a failure.
        return o.cases_run > 0 && o.cases_failed == o.cases_run ? kExitFailed : kExitOk;
      }
      if (!shard.empty()) throw InputError("--shard " + shard + ": the scenario has no 'sweep' section to split");
      const issmpc::RunOutcome o = issmpc::RunScenario(sc, Registry(), run_opts);
      if (o.status != issmpc::RunStatus::kSucceeded) {
        std::cerr << "issmpc: run failed: " << o.message << "\n  (log: " << o.run_dir << "/run.log)\n";
        return kExitFailed;
      }
      std::cout << o.run_dir << "\n";
      return kExitOk;
    }
    if (*certify) return CmdCertify(model_path, json);
    if (*ss) return CmdSteadyState(plant_name, input, json, plant_opts);
    if (*sim) return CmdSimulate(plant_name, input_file, var, sample_time_s, out, plant_opts);
  } catch (const InputError& e) {
    std::cerr << "issmpc: error: " << e.what() << "\n";
    return kExitBadInput;
  } catch (const std::exception& e) {
    std::cerr << "issmpc: failed: " << e.what() << "\n";
    return kExitFailed;
  }
  return kExitOk;
}

}  // namespace

int main(int argc, char** argv) {
  // Building the command-line parser can throw too (std::bad_alloc, CLI::ConstructionError), before
  // RunCli's own handlers are in place: no exception leaves the program uncaught.
  try {
    return RunCli(argc, argv);
  } catch (const std::exception& e) {
    std::cerr << "issmpc: failed: " << e.what() << "\n";
    return kExitFailed;
  }
}
