#include "tar_gz.hpp"

#include <cstdio>
#include <cstring>
#include <vector>

namespace grasplab::storage::detail {
namespace {

void octal(char* dst, std::size_t width, std::uint64_t v) {
  // width-1 octal digits (zero-padded, most significant first), then NUL
  dst[width - 1] = '\0';
  for (std::size_t i = width - 1; i-- > 0;) {
    dst[i] = static_cast<char>('0' + (v & 7));
    v >>= 3;
  }
}

}  // namespace

TarGzWriter::TarGzWriter(std::ostream& out) : out_(out) {
  // windowBits 15 + 16: gzip wrapper.
  ok_ = deflateInit2(&z_, 6, Z_DEFLATED, 15 + 16, 8, Z_DEFAULT_STRATEGY) == Z_OK;
}

TarGzWriter::~TarGzWriter() {
  deflateEnd(&z_);
}

Status TarGzWriter::write(const void* data, std::size_t n, int flush) {
  if (!ok_) return make_error("io_error", "archive stream is not usable");
  unsigned char buf[64 * 1024];
  z_.next_in = static_cast<Bytef*>(const_cast<void*>(data));
  z_.avail_in = static_cast<uInt>(n);
  do {
    z_.next_out = buf;
    z_.avail_out = sizeof buf;
    const int rc = deflate(&z_, flush);
    if (rc == Z_STREAM_ERROR) {
      ok_ = false;
      return make_error("io_error", "compressing the archive failed");
    }
    const std::size_t have = sizeof buf - z_.avail_out;
    if (have) out_.write(reinterpret_cast<const char*>(buf), static_cast<std::streamsize>(have));
    if (!out_) {
      ok_ = false;
      return make_error("io_error", "writing the archive failed (disk full or stream closed)");
    }
  } while (z_.avail_out == 0 || z_.avail_in > 0);
  return ok_status();
}

Status TarGzWriter::header(std::string_view name, std::uint64_t size, char type,
                           std::int64_t mtime_s) {
  if (name.empty() || name.size() > 99)
    return make_error("invalid_argument", "archive member name must be 1..99 bytes", "name");
  char h[512];
  std::memset(h, 0, sizeof h);
  std::memcpy(h, name.data(), name.size());
  octal(h + 100, 8, type == '5' ? 0755 : 0644);
  octal(h + 108, 8, 0);
  octal(h + 116, 8, 0);
  octal(h + 124, 12, size);
  octal(h + 136, 12, static_cast<std::uint64_t>(mtime_s < 0 ? 0 : mtime_s));
  std::memset(h + 148, ' ', 8);
  h[156] = type;
  std::memcpy(h + 257, "ustar", 6);
  std::memcpy(h + 263, "00", 2);
  std::memcpy(h + 265, "grasplab", 8);
  std::memcpy(h + 297, "grasplab", 8);
  unsigned sum = 0;
  for (unsigned char c : h) sum += c;
  std::snprintf(h + 148, 7, "%06o", sum);
  h[154] = '\0';
  h[155] = ' ';
  return write(h, sizeof h, Z_NO_FLUSH);
}

Status TarGzWriter::add_file(std::string_view name, std::string_view content,
                             std::int64_t mtime_s) {
  if (Status st = header(name, content.size(), '0', mtime_s); !st.ok()) return st;
  if (Status st = write(content.data(), content.size(), Z_NO_FLUSH); !st.ok()) return st;
  static const char kZeros[512] = {};
  const std::size_t pad = (512 - content.size() % 512) % 512;
  return write(kZeros, pad, Z_NO_FLUSH);
}

Status TarGzWriter::add_directory(std::string_view name, std::int64_t mtime_s) {
  std::string n(name);
  if (n.empty() || n.back() != '/') n += '/';
  return header(n, 0, '5', mtime_s);
}

Status TarGzWriter::finish() {
  if (finished_) return ok_status();
  finished_ = true;
  static const char kZeros[1024] = {};
  if (Status st = write(kZeros, sizeof kZeros, Z_FINISH); !st.ok()) return st;
  out_.flush();
  if (!out_) return make_error("io_error", "writing the archive failed");
  return ok_status();
}

}  // namespace grasplab::storage::detail
