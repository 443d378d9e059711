// Internal: a minimal streaming .tar.gz writer (POSIX ustar inside a gzip
// stream, zlib). Regular files and directories only; names <= 99 bytes.
#pragma once

#include <zlib.h>

#include <cstdint>
#include <ostream>
#include <string>
#include <string_view>

#include "grasplab/core/result.hpp"

namespace grasplab::storage::detail {

class TarGzWriter {
 public:
  explicit TarGzWriter(std::ostream& out);
  ~TarGzWriter();
  TarGzWriter(const TarGzWriter&) = delete;
  TarGzWriter& operator=(const TarGzWriter&) = delete;

  // mtime in seconds since the epoch.
  Status add_file(std::string_view name, std::string_view content, std::int64_t mtime_s);
  Status add_directory(std::string_view name, std::int64_t mtime_s);
  // Writes the end-of-archive blocks and the gzip trailer; io_error when the
  // stream failed at any point.
  Status finish();

 private:
  Status header(std::string_view name, std::uint64_t size, char type, std::int64_t mtime_s);
  Status write(const void* data, std::size_t n, int flush);

  std::ostream& out_;
  z_stream z_{};
  bool ok_ = false;
  bool finished_ = false;
};

}  // namespace grasplab::storage::detail
