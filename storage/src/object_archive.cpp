// Uploaded object archives (.zip, .tar.gz) read in memory with libarchive;
// the rules are in object_archive.hpp.
#include "grasplab/storage/object_archive.hpp"

#include <archive.h>
#include <archive_entry.h>
#include <zlib.h>

#include <memory>
#include <set>
#include <string>

#include "object_checks.hpp"

namespace grasplab::storage {
namespace {

struct ArchiveDeleter {
  void operator()(archive* a) const { archive_read_free(a); }
};

Error bad(std::string message) {
  return make_error("invalid_argument", std::move(message), "archive");
}

std::string quoted(const std::string& name) {
  // Names are shown to people: control characters become '?'.
  std::string out = "'";
  for (char c : name.substr(0, 200))
    out += (static_cast<unsigned char>(c) < 0x20 || c == 0x7f) ? '?' : c;
  if (name.size() > 200) out += "...";
  return out + "'";
}

// A gzip stream is checked whole (its CRC-32 and length trailer) before
// libarchive reads the tar inside: the tar reader stops at its end marker
// and would never see a damaged trailer. Stops once more than `limit` bytes
// came out (the decompressed-size limit, checked again per entry later).
Status check_gzip(std::span<const std::uint8_t> bytes, std::size_t limit) {
  z_stream z{};
  if (inflateInit2(&z, 16 + MAX_WBITS) != Z_OK) return make_error("io_error", "zlib init failed");
  z.next_in = const_cast<Bytef*>(bytes.data());
  z.avail_in = static_cast<uInt>(bytes.size());
  std::vector<Bytef> out(64 * 1024);
  std::size_t total = 0;
  int rc = Z_OK;
  while (rc == Z_OK) {
    z.next_out = out.data();
    z.avail_out = static_cast<uInt>(out.size());
    rc = inflate(&z, Z_NO_FLUSH);
    total += out.size() - z.avail_out;
    if (total > limit) {
      inflateEnd(&z);
      return bad("the archive decompresses to more than the " + std::to_string(limit) +
                 " bytes allowed");
    }
    if (rc == Z_BUF_ERROR && z.avail_in == 0) break;  // input ended early
  }
  inflateEnd(&z);
  if (rc != Z_STREAM_END)
    return make_error("corrupt",
                      "the .tar.gz archive is damaged or truncated (its gzip stream does not "
                      "check out after " +
                          std::to_string(total) + " bytes)",
                      "archive");
  return ok_status();
}

}  // namespace

Status check_object_file_path(std::string_view field, std::string_view path) {
  return detail::check_object_path(field, path);
}

Result<std::vector<ObjectFile>> read_object_archive(std::span<const std::uint8_t> bytes,
                                                    const ArchiveLimits& limits) {
  if (bytes.empty()) return bad("the archive is empty");
  if (bytes.size() > limits.max_archive_bytes)
    return bad("the archive is " + std::to_string(bytes.size()) + " bytes, more than the " +
               std::to_string(limits.max_archive_bytes) + " allowed");
  if (bytes.size() >= 2 && bytes[0] == 0x1f && bytes[1] == 0x8b) {
    // tar headers and padding add at most 1 KiB per entry to the file data.
    const std::size_t limit = limits.max_total_bytes + (limits.max_entries + 2) * 1024;
    if (Status st = check_gzip(bytes, limit); !st.ok()) return st.error();
  }
  std::unique_ptr<archive, ArchiveDeleter> a(archive_read_new());
  if (!a) return make_error("io_error", "out of memory opening the archive");
  // Only the two formats we document, and only gzip (or no) compression.
  archive_read_support_format_zip(a.get());
  archive_read_support_format_tar(a.get());
  archive_read_support_filter_gzip(a.get());
  if (archive_read_open_memory(a.get(), bytes.data(), bytes.size()) != ARCHIVE_OK)
    return make_error("corrupt",
                      std::string("not a .zip or .tar.gz archive: ") +
                          (archive_error_string(a.get()) ? archive_error_string(a.get()) : "?"),
                      "archive");

  std::vector<ObjectFile> files;
  std::set<std::string> seen;
  std::size_t entries = 0;
  std::size_t total = 0;
  for (;;) {
    archive_entry* e = nullptr;
    const int rc = archive_read_next_header(a.get(), &e);
    if (rc == ARCHIVE_EOF) break;
    if (rc != ARCHIVE_OK && rc != ARCHIVE_WARN) {
      const char* msg = archive_error_string(a.get());
      return make_error("corrupt",
                        "the archive is damaged or truncated after " +
                            std::to_string(files.size()) + " files: " + (msg ? msg : "?"),
                        "archive");
    }
    const char* raw_name = archive_entry_pathname(e);
    std::string name = raw_name ? raw_name : "";
    if (++entries > limits.max_entries)
      return bad("the archive has more than " + std::to_string(limits.max_entries) + " entries");
    const mode_t type = archive_entry_filetype(e);
    if (archive_entry_hardlink(e) != nullptr)
      return bad("entry " + quoted(name) + " is a hard link; only regular files are allowed");
    if (type == AE_IFDIR) continue;
    if (type == AE_IFLNK)
      return bad("entry " + quoted(name) + " is a symbolic link; only regular files are allowed");
    if (type != AE_IFREG)
      return bad("entry " + quoted(name) +
                 " is a device, FIFO or socket; only regular files are allowed");
    if (Status st = detail::check_object_path("archive", name); !st.ok())
      return bad("entry " + quoted(name) +
                 " has a path that could escape its folder (absolute, '..', '.', empty part, "
                 "'\\\\', ':' or a control character)");
    if (!seen.insert(name).second) return bad("entry " + quoted(name) + " appears twice");
    if (files.size() + 1 > limits.max_files)
      return bad("the archive has more than " + std::to_string(limits.max_files) + " files");
    if (archive_entry_size_is_set(e) && archive_entry_size(e) > 0 &&
        static_cast<std::uint64_t>(archive_entry_size(e)) > limits.max_file_bytes)
      return bad("entry " + quoted(name) + " is " + std::to_string(archive_entry_size(e)) +
                 " bytes, more than the " + std::to_string(limits.max_file_bytes) +
                 " allowed per file");
    // Read counting the bytes that actually come out: headers can lie.
    ObjectFile f;
    f.path = name;
    char buf[64 * 1024];
    for (;;) {
      const la_ssize_t n = archive_read_data(a.get(), buf, sizeof buf);
      if (n == 0) break;
      if (n < 0) {
        const char* msg = archive_error_string(a.get());
        return make_error(
            "corrupt", "entry " + quoted(name) + " is damaged or truncated: " + (msg ? msg : "?"),
            "archive");
      }
      const auto un = static_cast<std::size_t>(n);
      if (f.bytes.size() + un > limits.max_file_bytes)
        return bad("entry " + quoted(name) + " decompresses to more than the " +
                   std::to_string(limits.max_file_bytes) + " bytes allowed per file");
      if (total + un > limits.max_total_bytes)
        return bad("the archive decompresses to more than the " +
                   std::to_string(limits.max_total_bytes) + " bytes allowed (at entry " +
                   quoted(name) + ")");
      f.bytes.insert(f.bytes.end(), buf, buf + un);
      total += un;
    }
    files.push_back(std::move(f));
  }
  if (files.empty()) return bad("the archive holds no files");

  // Strip one top-level folder shared by every file ("mug/mug.json" -> "mug.json").
  const std::size_t slash = files.front().path.find('/');
  if (slash != std::string::npos) {
    const std::string prefix = files.front().path.substr(0, slash + 1);
    bool shared = true;
    for (const ObjectFile& f : files)
      if (f.path.size() <= prefix.size() || f.path.compare(0, prefix.size(), prefix) != 0)
        shared = false;
    if (shared)
      for (ObjectFile& f : files) f.path.erase(0, prefix.size());
  }
  return files;
}

}  // namespace grasplab::storage
