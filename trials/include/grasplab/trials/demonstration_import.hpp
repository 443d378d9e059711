// Demonstrations recorded outside grasplab (docs/import.md), imported into a
// study: a folder of PCD files (one segmented object each; any PCL-readable
// encoding, with or without colour) with a JSON beside each (label, gripper
// pose and frame, optional finger pressures, head image, ground truth).
// Behind `grasplab learn import` and POST /api/demonstrations/import.
//
// Everything is checked before the database is touched; with rejections and
// without skip_bad nothing is stored. The import is one transaction: a study
// found by id or by name (created when missing), its condition "imported",
// the environment "imported data", one completed session of the account
// "importer" holding the demonstrations.
#pragma once

#include <cstdint>
#include <map>
#include <string>
#include <utility>
#include <vector>

#include "grasplab/core/point_cloud.hpp"
#include "grasplab/core/result.hpp"
#include "grasplab/storage/records.hpp"

namespace grasplab::storage {
class Store;
}

namespace grasplab::trials {

inline constexpr std::size_t kMaxImportPcdBytes = 256u * 1024 * 1024;  // one PCD file
inline constexpr std::size_t kMaxImportFiles = 10000;                  // PCD files per import

// A PCD file decoded, with its 'label' field when present. Errors name the file.
struct LoadedPcd {
  PointCloud cloud;
  std::vector<std::uint32_t> labels;  // empty: no label field
};
Result<LoadedPcd> load_pcd_file(const std::string& path);
// Distinct values of the label field.
std::size_t distinct_labels(const LoadedPcd& l);
// The *.pcd files of a directory (not its subdirectories), sorted by name;
// out_of_range beyond `limit`.
Result<std::vector<std::string>> pcd_files(const std::string& dir, std::size_t limit);
// A whole file, refused (out_of_range) above max_bytes.
Result<std::string> read_file_bounded(const std::string& path, std::size_t max_bytes);

struct ImportOptions {
  std::string study;      // an existing study's id, or a name (created when missing)
  bool skip_bad = false;  // store the good ones even when some are rejected
  bool dry_run = false;   // check only
  std::size_t max_files = kMaxImportFiles;  // 1 .. 100000
  std::string source = {};                  // for a new study's description ("recordings/")
  std::int64_t now_ms = 0;
};

struct ImportReport {
  std::size_t files = 0;  // .pcd files found
  std::size_t imported = 0;
  std::size_t would_import = 0;                               // checked good (dry run)
  std::vector<std::pair<std::string, std::string>> rejected;  // file name, reason
  std::int64_t study_id = 0;
  std::string study_name;
  std::map<std::string, int> per_label;
  bool stored = false;  // the transaction committed
};

// Imports the folder `dir`. store may be null for a dry run. Errors (nothing
// stored): invalid_argument for the options, not_found for no directory or
// an unknown study id, invalid_argument "no .pcd files"; storage errors.
// Rejections are not errors: they are in the report (stored false unless
// skip_bad and something good remained).
Result<ImportReport> import_demonstrations(storage::Store* store, const std::string& dir,
                                           const ImportOptions& options);

// The same on the files of an upload (an archive read with
// storage::read_object_archive): written into a private temporary folder
// first; messages name the files as uploaded.
Result<ImportReport> import_demonstration_files(storage::Store* store,
                                                const std::vector<storage::ObjectFile>& files,
                                                const ImportOptions& options);

}  // namespace grasplab::trials
