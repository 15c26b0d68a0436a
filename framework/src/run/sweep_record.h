#pragma once
// Internal to the run layer: the shard record shards/shard-<I>-of-<N>.json (sweep.h) — every case of
// a sweep with the statuses of the cases one shard ran. A shard writes it (sweep_shards.cpp) and the
// merge reads it back (sweep_merge.cpp); its fields are named here only.
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "issmpc/scenario.h"
#include "issmpc/sweep.h"

namespace issmpc::internal {

/// One case of a sweep as the records hold it.
struct CaseRecord {
  SweepCase sweep_case;
  SweepCaseStatus status = SweepCaseStatus::kNotRun;
  std::string message;
  std::string dir;  ///< the case's run folder (absolute, or as given); empty for a case not run here
};

/// A case's entry in a shard record or in sweep.json: index, id, overrides, status, message and, when
/// it ran, `relative_dir` as its folder.
nlohmann::json CaseJson(const CaseRecord& record, const std::string& relative_dir);

/// "I-of-N", the shard's part of its record's and marker's names.
std::string ShardText(int shard_index, int shard_count);

/// <sweep_dir>/shards/shard-I-of-N.json, where shard I of N writes its record.
std::string ShardRecordPath(const std::string& sweep_dir, int shard_index, int shard_count);

/// The record of shard `shard_index` of `shard_count` of the sweep of `scenario`: its axes and figure
/// settings and every case, each folder under cases/.
nlohmann::json ShardRecordJson(const Scenario& scenario, int shard_index, int shard_count,
                               const std::vector<CaseRecord>& records);

/// A JSON file's content; InputError naming the file when it is not valid JSON (or cannot be read).
nlohmann::json ReadJsonFile(const std::string& path);

/// Every shard record (shards/*.json) of the sweep folders `dirs` folded into one list of cases, in
/// expansion order: a case's status is that of the record that ran it (succeeded wins when several
/// did), its folder that record's folder joined with the case's. *first gets the first record read.
/// InputError when a folder holds no shard record, a file is not one, or a record belongs to another
/// sweep than the first (another scenario name, other axes, or cases at other positions).
std::vector<CaseRecord> ReadShardRecords(const std::vector<std::string>& dirs, nlohmann::json* first);

}  // namespace issmpc::internal
