// Exports for researchers and tools (SPEC §4 "Exports"):
//   - a demonstration as a binary PCD file (readable by PCL's tools) plus a
//     JSON metadata document (pose, frame, label, pressures, ids, ground truth);
//   - the event log and the per-participant metrics as CSV (RFC 4180:
//     CRLF line ends, fields with , " CR LF quoted, quotes doubled);
//   - a whole study as one .tar.gz archive (ustar + gzip).
// Every function reports failures as values: not_found (unknown id),
// io_error (cannot write the path / stream), and the store's errors.
#pragma once

#include <cstdint>
#include <filesystem>
#include <ostream>
#include <string>
#include <string_view>

#include "grasplab/core/result.hpp"
#include "grasplab/storage/store.hpp"

namespace grasplab::storage {

// JSON metadata of a demonstration (ground truth included when given).
std::string demonstration_metadata_json(const Demonstration& d, const GroundTruth* truth);

// Writes <dir>/demonstration_<id>.pcd and <dir>/demonstration_<id>.json
// (dir is created when missing).
Status export_demonstration(Store& store, std::int64_t demonstration_id,
                            const std::filesystem::path& dir);

// Columns: event_id,session_id,user_id,condition_id,time_ms,type,payload_json
Status export_events_csv(Store& store, std::int64_t study_id, std::ostream& out);

// One row per participant of the study (summed over their sessions):
// user_id,username,condition_id,condition_name,feedback_level,sessions,
// successful_pickups,failed_pickups,successful_placements,failed_placements,
// correct_placement_rate,best_score
// correct_placement_rate = successful / (successful + failed placements),
// empty when the participant placed nothing.
Status export_participant_metrics_csv(Store& store, std::int64_t study_id, std::ostream& out);

// Archive layout (all under "study_<id>/"):
//   study.json, conditions.csv, sessions.csv, events.csv, metrics.csv,
//   demonstrations/demonstration_<id>.pcd and .json (every demonstration of the study)
Status export_study_archive(Store& store, std::int64_t study_id, std::ostream& out);
Status export_study_archive(Store& store, std::int64_t study_id,
                            const std::filesystem::path& tar_gz_path);

// RFC 4180 field quoting (exposed for the server's own CSV routes).
std::string csv_field(std::string_view s);

}  // namespace grasplab::storage
