// Reading an uploaded object archive (.zip or .tar.gz, via libarchive) into
// the files of a library object, entirely in memory: nothing is written to
// disk here. Every entry is checked before its data is read:
//   - only regular files (and directories, which are skipped); a symlink,
//     hard link, device, FIFO or socket is refused;
//   - names are relative, '/'-separated, without an empty, "." or ".."
//     part, a backslash, ':' or a control character (check_object_path);
//   - counts and sizes stay under ArchiveLimits, counted while
//     decompressing (a zip bomb stops at the first byte over the limit,
//     whatever its header claims).
// Errors: "invalid_argument", field "archive", the message naming the entry
// ("entry 'mesh/../../x' ...") or the limit; "corrupt" for a damaged or
// truncated archive (naming the entry being read when known).
#pragma once

#include <cstddef>
#include <cstdint>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "grasplab/core/result.hpp"
#include "grasplab/storage/records.hpp"

namespace grasplab::storage {

struct ArchiveLimits {
  std::size_t max_archive_bytes = 64ull << 20;    // the compressed upload
  std::size_t max_files = kMaxObjectFiles;        // regular files
  std::size_t max_entries = 256;                  // files + directories
  std::size_t max_file_bytes = 64ull << 20;       // one decompressed file
  std::size_t max_total_bytes = kMaxObjectBytes;  // all decompressed files
};

// The files of the archive in archive order. A single top-level directory
// holding everything (as `zip -r mug.zip mug/` makes) is stripped, so
// paths are relative to it.
Result<std::vector<ObjectFile>> read_object_archive(std::span<const std::uint8_t> archive,
                                                    const ArchiveLimits& limits = {});

// The path rule of an object's files (as for archive entries): relative,
// '/'-separated, no empty, "." or ".." part, no backslash, ':' or control
// character, 1..kMaxObjectFilePath bytes. invalid_argument naming `field`.
Status check_object_file_path(std::string_view field, std::string_view path);

}  // namespace grasplab::storage
