// The object library repository for both backends (object_library_impl.hpp)
// and the checks of its records.
#include <cmath>
#include <set>

#include "object_library_impl.hpp"
#include "pg_repos.hpp"
#include "sqlite_repos.hpp"

namespace grasplab::storage::detail {
namespace {

Error invalid(std::string field, std::string message) {
  return make_error("invalid_argument", std::move(message), std::move(field));
}

struct SqliteTraits {
  // BEGIN IMMEDIATE: one writer at a time orders the version numbering.
  static constexpr const char* kLockName = nullptr;
};
struct PgTraits {
  // Concurrent uploads of one name wait here, so each gets its own version.
  static constexpr const char* kLockName =
      "SELECT pg_advisory_xact_lock(hashtext('grasplab.object:' || ?))";
};

}  // namespace

Status check_object_path(std::string_view field, std::string_view path) {
  if (path.empty() || path.size() > kMaxObjectFilePath)
    return invalid(std::string(field), std::string(field) + " must be 1.." +
                                           std::to_string(kMaxObjectFilePath) + " bytes long");
  if (path.front() == '/')
    return invalid(std::string(field), std::string(field) + " '" + std::string(path) +
                                           "' must be relative (no leading '/')");
  for (unsigned char c : path)
    if (c < 0x20 || c == 0x7f || c == '\\' || c == ':')
      return invalid(std::string(field), std::string(field) + " '" + std::string(path) +
                                             "' has a control character, '\\\\' or ':'");
  std::size_t start = 0;
  while (start <= path.size()) {
    const std::size_t end = std::min(path.find('/', start), path.size());
    const std::string_view part = path.substr(start, end - start);
    if (part.empty() || part == "." || part == "..")
      return invalid(std::string(field), std::string(field) + " '" + std::string(path) +
                                             "' has an empty, '.' or '..' part");
    start = end + 1;
  }
  return ok_status();
}

Status check_library_object(const NewLibraryObject& o) {
  GL_TRY(check_token("name", o.name, kMaxObjectName));
  GL_TRY(check_json("description_json", o.description_json, kMaxJson));
  if (o.files.empty() || o.files.size() > kMaxObjectFiles)
    return invalid("files", "an object has 1.." + std::to_string(kMaxObjectFiles) + " files (got " +
                                std::to_string(o.files.size()) + ")");
  std::set<std::string> paths;
  std::size_t total = 0;
  for (std::size_t i = 0; i < o.files.size(); ++i) {
    const std::string field = "files[" + std::to_string(i) + "]";
    GL_TRY(check_object_path(field, o.files[i].path));
    if (!paths.insert(o.files[i].path).second)
      return invalid(field, "file " + o.files[i].path + " appears twice");
    total += o.files[i].bytes.size();
  }
  if (total > kMaxObjectBytes)
    return invalid("files", "an object's files must total at most " +
                                std::to_string(kMaxObjectBytes) + " bytes (got " +
                                std::to_string(total) + ")");
  if (!paths.contains(o.description_file))
    return invalid("description_file",
                   "description_file '" + o.description_file + "' is not among the files");
  for (double v : {o.extent_m.x, o.extent_m.y, o.extent_m.z})
    if (!std::isfinite(v) || v <= 0 || v > 100)
      return invalid("extent_m", "extent_m must be finite and in (0, 100] metres");
  if (!std::isfinite(o.mass_kg) || o.mass_kg <= 0 || o.mass_kg > 1000)
    return invalid("mass_kg", "mass_kg must be in (0, 1000]");
  GL_TRY(check_range("hull_count", o.hull_count, 1, 1000));
  if (o.previews.size() > kMaxObjectPreviews)
    return invalid("previews", "at most " + std::to_string(kMaxObjectPreviews) + " previews");
  for (std::size_t i = 0; i < o.previews.size(); ++i) {
    static constexpr std::uint8_t kPng[] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n'};
    const auto& p = o.previews[i];
    const std::string field = "previews[" + std::to_string(i) + "]";
    if (p.size() > kMaxPreviewBytes)
      return invalid(field,
                     field + " must be at most " + std::to_string(kMaxPreviewBytes) + " bytes");
    if (p.size() < sizeof kPng || !std::equal(std::begin(kPng), std::end(kPng), p.begin()))
      return invalid(field, field + " is not a PNG image");
  }
  GL_TRY(check_opt_id("created_by", o.created_by));
  return ok_status();
}

Status check_object_set(const NewObjectSet& s) {
  GL_TRY(check_text("name", s.name, 1, kMaxName));
  for (char c : s.name)
    if (c == '@' || static_cast<unsigned char>(c) < 0x20)
      return invalid("name", "an object set name may not contain '@' or control characters");
  if (s.members.empty() || s.members.size() > kMaxSetMembers)
    return invalid("members", "an object set has 1.." + std::to_string(kMaxSetMembers) +
                                  " members (got " + std::to_string(s.members.size()) + ")");
  for (std::size_t i = 0; i < s.members.size(); ++i) {
    const std::string field = "members[" + std::to_string(i) + "]";
    const ObjectSetMember& m = s.members[i];
    if (m.builtin.has_value() == m.object_id.has_value())
      return invalid(field, field + " must be exactly one of a built-in name or a library object");
    if (m.builtin) GL_TRY(check_token(field, *m.builtin, kMaxObjectName));
    if (m.object_id) GL_TRY(check_id(field, *m.object_id));
  }
  GL_TRY(check_opt_id("created_by", s.created_by));
  return ok_status();
}

std::unique_ptr<ObjectLibraryRepository> make_object_library(Db& db) {
  return std::make_unique<ObjectLibraryImpl<Db, SqliteTraits>>(db);
}

namespace pg {
std::unique_ptr<ObjectLibraryRepository> make_object_library(Db& db) {
  return std::make_unique<ObjectLibraryImpl<Db, PgTraits>>(db);
}
}  // namespace pg

}  // namespace grasplab::storage::detail
