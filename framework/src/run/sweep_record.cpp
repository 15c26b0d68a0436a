#include "sweep_record.h"

#include <algorithm>
#include <filesystem>

#include "issmpc/error.h"
#include "issmpc/files.h"

namespace issmpc {

const char* ToString(SweepCaseStatus status) {
  switch (status) {
    case SweepCaseStatus::kSucceeded:
      return "succeeded";
    case SweepCaseStatus::kFailed:
      return "failed";
    case SweepCaseStatus::kNotRun:
      return "not_run";
  }
  return "not_run";
}

namespace internal {
namespace fs = std::filesystem;
using nlohmann::json;

namespace {

SweepCaseStatus StatusFromString(const std::string& s) {
  if (s == "succeeded") return SweepCaseStatus::kSucceeded;
  if (s == "failed") return SweepCaseStatus::kFailed;
  return SweepCaseStatus::kNotRun;
}

std::string AxesSignature(const json& record) { return record.at("axes").dump() + record.at("scenario").dump(); }

/// The shard records of a sweep folder, sorted (an InputError when there are none).
std::vector<std::string> ShardFiles(const std::string& dir) {
  const fs::path shards = fs::path(dir) / "shards";
  std::vector<std::string> files;
  if (fs::is_directory(shards)) {
    for (const auto& e : fs::directory_iterator(shards)) {
      if (e.path().extension() == ".json") files.push_back(e.path().string());
    }
  }
  std::sort(files.begin(), files.end());
  if (files.empty()) {
    throw InputError("merge: " + dir +
                     " is not a sweep folder (no shards/*.json; run the sweep with issmpc run "
                     "SCENARIO [--shard I/N] first)");
  }
  return files;
}

/// The cases of the sweep, from its first shard record (every case, none run yet).
std::vector<CaseRecord> CasesOf(const json& rec) {
  std::vector<CaseRecord> records;
  for (const auto& c : rec["cases"]) {
    CaseRecord r;
    r.sweep_case.index = c["index"].get<int>();
    r.sweep_case.id = c["id"].get<std::string>();
    for (const auto& o : c["overrides"]) {
      r.sweep_case.overrides.emplace_back(o["key"].get<std::string>(), o["value"].get<std::string>());
    }
    records.push_back(r);
  }
  return records;
}

/// The statuses of record `rec` (file `f` in sweep folder `dir`) into `records`, the cases of the
/// first record (`first_file`).
void FoldRecord(const json& rec, const std::string& f, const std::string& dir, const std::string& first_file,
                std::vector<CaseRecord>* records) {
  for (const auto& c : rec["cases"]) {
    const std::size_t i = c["index"].get<std::size_t>();
    if (i >= records->size() || (*records)[i].sweep_case.id != c["id"].get<std::string>()) {
      throw InputError("merge: " + f + " lists case " + c["id"].get<std::string>() + " that " + first_file +
                       " does not have at that position");
    }
    const SweepCaseStatus st = StatusFromString(c["status"].get<std::string>());
    if (st == SweepCaseStatus::kNotRun) continue;
    CaseRecord& r = (*records)[i];
    // A case found twice (two shard records in one folder, or copies): the succeeded one counts.
    if (r.status == SweepCaseStatus::kSucceeded) continue;
    r.status = st;
    r.message = c.value("message", "");
    r.dir = (fs::path(dir) / c.value("dir", "cases/" + r.sweep_case.id)).string();
  }
}

}  // namespace

json CaseJson(const CaseRecord& r, const std::string& relative_dir) {
  json ov = json::array();
  for (const auto& [k, v] : r.sweep_case.overrides) ov.push_back({{"key", k}, {"value", v}});
  json j = {{"index", r.sweep_case.index},
            {"id", r.sweep_case.id},
            {"overrides", ov},
            {"status", ToString(r.status)},
            {"message", r.message}};
  if (r.status != SweepCaseStatus::kNotRun) j["dir"] = relative_dir;
  return j;
}

std::string ShardText(int shard_index, int shard_count) {
  return std::to_string(shard_index) + "-of-" + std::to_string(shard_count);
}

std::string ShardRecordPath(const std::string& sweep_dir, int shard_index, int shard_count) {
  return (fs::path(sweep_dir) / "shards" / ("shard-" + ShardText(shard_index, shard_count) + ".json")).string();
}

json ShardRecordJson(const Scenario& scenario, int shard_index, int shard_count,
                     const std::vector<CaseRecord>& records) {
  json record = {
      {"format", "issmpc-sweep-shard"},
      {"version", 1},
      {"scenario", scenario.name()},
      {"scenario_file", scenario.path()},
      {"shard", {{"index", shard_index}, {"count", shard_count}}},
      {"axes", json::array()},
      {"figures", {{"enabled", scenario.figure_output().enabled}, {"formats", scenario.figure_output().formats}}},
      {"cases", json::array()}};
  for (const auto& a : scenario.sweep()) record["axes"].push_back({{"key", a.key}, {"values", a.values}});
  for (const auto& r : records) record["cases"].push_back(CaseJson(r, "cases/" + r.sweep_case.id));
  return record;
}

json ReadJsonFile(const std::string& path) {
  try {
    return json::parse(ReadFile(path));
  } catch (const json::exception& e) {
    throw InputError(path + ": not valid JSON: " + e.what());
  }
}

std::vector<CaseRecord> ReadShardRecords(const std::vector<std::string>& dirs, json* first) {
  std::vector<CaseRecord> records;
  std::string first_file;
  for (const auto& dir : dirs) {
    for (const auto& f : ShardFiles(dir)) {
      const json rec = ReadJsonFile(f);
      if (!rec.contains("format") || rec["format"] != "issmpc-sweep-shard" || !rec.contains("cases") ||
          !rec.contains("axes")) {
        throw InputError(f + ": not a sweep shard record");
      }
      if (first->is_null()) {
        *first = rec;
        first_file = f;
        records = CasesOf(rec);
      } else if (AxesSignature(rec) != AxesSignature(*first)) {
        throw InputError("merge: " + f + " belongs to another sweep than " + first_file +
                         " (different scenario name or sweep axes)");
      }
      FoldRecord(rec, f, dir, first_file, &records);
    }
  }
  return records;
}

}  // namespace internal
}  // namespace issmpc
