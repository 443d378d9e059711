// Internal: the object library repository, written once for both backends.
// The SQLite (sqlite_objects.cpp) and PostgreSQL (pg_objects.cpp) layers
// have the same Db/Stmt shape (`?` placeholders, typed binds and columns),
// so the SQL here is portable; Traits supplies what differs:
//   Traits::kLockName  SQL taking a per-name lock for the version
//                      numbering (nullptr: the backend's single writer
//                      already orders concurrent uploads).
#pragma once

#include <algorithm>
#include <mutex>
#include <set>
#include <string>
#include <vector>

#include "grasplab/storage/store.hpp"
#include "object_checks.hpp"
#include "validate.hpp"

namespace grasplab::storage::detail {

#ifndef GL_TRY
#define GL_TRY(expr)                                      \
  do {                                                    \
    if (auto _st = (expr); !_st.ok()) return _st.error(); \
  } while (0)
#endif
#ifndef GL_LOCK
#define GL_LOCK(db) std::lock_guard<std::recursive_mutex> _lock((db).mutex())
#endif
#define GL_OBJ_PREPARE(var, db, sql)                       \
  auto var##_prepared = (db).prepare(sql);                 \
  if (!var##_prepared.ok()) return var##_prepared.error(); \
  auto& var = *var##_prepared

inline constexpr const char* kLibObjCols =
    "o.id, o.name, o.version, o.description_file, o.description_json, o.extent_x, o.extent_y, "
    "o.extent_z, o.mass_kg, o.hull_count, o.total_bytes, o.created_by, o.created_at_ms, "
    "(SELECT count(*) FROM library_object_files f WHERE f.object_id = o.id), "
    "(SELECT count(*) FROM library_object_previews p WHERE p.object_id = o.id)";

template <class Stmt>
LibraryObject read_library_object(const Stmt& s) {
  LibraryObject o;
  o.id = s.i64(0);
  o.name = s.text(1);
  o.version = s.i64(2);
  o.description_file = s.text(3);
  o.description_json = s.text(4);
  o.extent_m = {s.f64(5), s.f64(6), s.f64(7)};
  o.mass_kg = s.f64(8);
  o.hull_count = s.i64(9);
  o.total_bytes = s.i64(10);
  o.created_by = s.opt_i64(11);
  o.created_at_ms = s.i64(12);
  o.file_count = s.i64(13);
  o.preview_count = s.i64(14);
  return o;
}

template <class Db, class Traits>
class ObjectLibraryImpl final : public ObjectLibraryRepository {
 public:
  explicit ObjectLibraryImpl(Db& db) : db_(db) {}

  Result<LibraryObject> add_object(const NewLibraryObject& o) override {
    GL_TRY(check_library_object(o));
    std::int64_t total = 0;
    for (const ObjectFile& f : o.files) total += static_cast<std::int64_t>(f.bytes.size());
    GL_LOCK(db_);
    return db_.write("add library object", [&]() -> Result<LibraryObject> {
      if constexpr (Traits::kLockName != nullptr) {
        GL_OBJ_PREPARE(l, db_, Traits::kLockName);
        l.bind(1, o.name);
        GL_TRY(l.step("lock object name"));
      }
      GL_OBJ_PREPARE(v, db_,
                     "SELECT coalesce(max(version), 0) FROM library_objects WHERE name = ?");
      v.bind(1, o.name);
      Result<bool> row = v.step("next object version");
      if (!row.ok()) return row.error();
      const std::int64_t version = v.i64(0) + 1;
      GL_OBJ_PREPARE(s, db_,
                     "INSERT INTO library_objects(name, version, description_file, "
                     "description_json, extent_x, extent_y, extent_z, mass_kg, hull_count, "
                     "total_bytes, created_by, created_at_ms) VALUES(?,?,?,?,?,?,?,?,?,?,?,?)");
      s.bind(1, o.name).bind(2, version).bind(3, o.description_file).bind(4, o.description_json);
      s.bind(5, o.extent_m.x).bind(6, o.extent_m.y).bind(7, o.extent_m.z).bind(8, o.mass_kg);
      s.bind(9, o.hull_count).bind(10, total).bind(11, o.created_by).bind(12, o.created_at_ms);
      GL_TRY(s.run("add library object"));
      const std::int64_t id = db_.last_insert_id();
      for (const ObjectFile& f : o.files) {
        GL_OBJ_PREPARE(fs, db_,
                       "INSERT INTO library_object_files(object_id, path, bytes) VALUES(?,?,?)");
        fs.bind(1, id).bind(2, f.path).bind_blob(3, f.bytes);
        GL_TRY(fs.run("store an object file"));
      }
      for (std::size_t n = 0; n < o.previews.size(); ++n) {
        GL_OBJ_PREPARE(ps, db_,
                       "INSERT INTO library_object_previews(object_id, n, png) VALUES(?,?,?)");
        ps.bind(1, id).bind(2, static_cast<std::int64_t>(n)).bind_blob(3, o.previews[n]);
        GL_TRY(ps.run("store an object preview"));
      }
      return get_locked(id);
    });
  }

  Result<LibraryObject> get_object(std::int64_t id) override {
    GL_LOCK(db_);
    return get_locked(id);
  }

  Result<LibraryObject> find_object(const std::string& name,
                                    std::optional<std::int64_t> version) override {
    GL_LOCK(db_);
    static const std::string q_latest = std::string("SELECT ") + kLibObjCols +
                                        " FROM library_objects o WHERE o.name = ? ORDER BY "
                                        "o.version DESC LIMIT 1";
    static const std::string q_version = std::string("SELECT ") + kLibObjCols +
                                         " FROM library_objects o WHERE o.name = ? AND "
                                         "o.version = ?";
    GL_OBJ_PREPARE(s, db_, version ? q_version.c_str() : q_latest.c_str());
    s.bind(1, name);
    if (version) s.bind(2, *version);
    Result<bool> row = s.step("find library object");
    if (!row.ok()) return row.error();
    if (!*row)
      return make_error("not_found", "no library object " + name +
                                         (version ? "@" + std::to_string(*version) : ""));
    return read_library_object(s);
  }

  Result<std::vector<LibraryObject>> list_objects() override {
    GL_LOCK(db_);
    static const std::string q =
        std::string("SELECT ") + kLibObjCols + " FROM library_objects o ORDER BY o.name, o.version";
    GL_OBJ_PREPARE(s, db_, q.c_str());
    std::vector<LibraryObject> out;
    for (;;) {
      Result<bool> row = s.step("list library objects");
      if (!row.ok()) return row.error();
      if (!*row) break;
      out.push_back(read_library_object(s));
    }
    return out;
  }

  Result<std::vector<ObjectFile>> object_files(std::int64_t id) override {
    GL_LOCK(db_);
    Result<LibraryObject> o = get_locked(id);
    if (!o.ok()) return o.error();
    GL_OBJ_PREPARE(s, db_,
                   "SELECT path, bytes FROM library_object_files WHERE object_id = ? ORDER BY "
                   "path");
    s.bind(1, id);
    std::vector<ObjectFile> out;
    for (;;) {
      Result<bool> row = s.step("read object files");
      if (!row.ok()) return row.error();
      if (!*row) break;
      out.push_back({s.text(0), s.blob(1)});
    }
    return out;
  }

  Result<std::vector<std::uint8_t>> object_preview(std::int64_t id, std::int64_t n) override {
    GL_LOCK(db_);
    GL_OBJ_PREPARE(s, db_, "SELECT png FROM library_object_previews WHERE object_id = ? AND n = ?");
    s.bind(1, id).bind(2, n);
    Result<bool> row = s.step("read object preview");
    if (!row.ok()) return row.error();
    if (!*row)
      return make_error("not_found", "library object " + std::to_string(id) + " has no preview " +
                                         std::to_string(n));
    return s.blob(0);
  }

  Status delete_object(std::int64_t id) override {
    GL_LOCK(db_);
    return db_.write("delete library object", [&]() -> Status {
      Result<LibraryObject> o = get_locked(id);
      if (!o.ok()) return o.error();
      GL_OBJ_PREPARE(u, db_,
                     "SELECT s.name, (SELECT e.name FROM environments e WHERE e.object_set = "
                     "s.name ORDER BY e.id LIMIT 1) FROM object_set_members m JOIN object_sets s "
                     "ON s.id = m.set_id WHERE m.object_id = ? ORDER BY s.name LIMIT 1");
      u.bind(1, id);
      Result<bool> row = u.step("check object use");
      if (!row.ok()) return row.error();
      if (*row) {
        const std::string what = o->name + "@" + std::to_string(o->version);
        if (!u.is_null(1))
          return make_error("conflict", "library object " + what + " is in object set " +
                                            u.text(0) + ", which environment " + u.text(1) +
                                            " uses");
        return make_error("conflict", "library object " + what + " is in object set " + u.text(0) +
                                          " (delete the set first)");
      }
      GL_OBJ_PREPARE(d, db_, "DELETE FROM library_objects WHERE id = ?");
      d.bind(1, id);
      GL_TRY(d.run("delete library object"));
      return ok_status();
    });
  }

  Result<ObjectSet> create_set(const NewObjectSet& ns) override {
    GL_TRY(check_object_set(ns));
    GL_LOCK(db_);
    return db_.write("create object set", [&]() -> Result<ObjectSet> {
      {
        GL_OBJ_PREPARE(c, db_, "SELECT count(*) FROM object_sets WHERE name = ?");
        c.bind(1, ns.name);
        Result<bool> row = c.step("check object set name");
        if (!row.ok()) return row.error();
        if (c.i64(0) > 0)
          return make_error("conflict", "object set " + ns.name + " already exists", "name");
      }
      for (std::size_t i = 0; i < ns.members.size(); ++i) {
        const ObjectSetMember& m = ns.members[i];
        if (!m.object_id) continue;
        GL_OBJ_PREPARE(c, db_, "SELECT count(*) FROM library_objects WHERE id = ?");
        c.bind(1, *m.object_id);
        Result<bool> row = c.step("check set member");
        if (!row.ok()) return row.error();
        if (c.i64(0) == 0)
          return make_error("not_found",
                            "library object " + std::to_string(*m.object_id) + " does not exist",
                            "members[" + std::to_string(i) + "]");
      }
      GL_OBJ_PREPARE(s, db_,
                     "INSERT INTO object_sets(name, created_by, created_at_ms, varied_poses) "
                     "VALUES(?,?,?,?)");
      s.bind(1, ns.name).bind(2, ns.created_by).bind(3, ns.created_at_ms);
      s.bind(4, static_cast<std::int64_t>(ns.varied_poses ? 1 : 0));
      GL_TRY(s.run("create object set"));
      const std::int64_t id = db_.last_insert_id();
      for (std::size_t i = 0; i < ns.members.size(); ++i) {
        GL_OBJ_PREPARE(m, db_,
                       "INSERT INTO object_set_members(set_id, position, builtin, object_id) "
                       "VALUES(?,?,?,?)");
        m.bind(1, id).bind(2, static_cast<std::int64_t>(i)).bind(3, ns.members[i].builtin);
        m.bind(4, ns.members[i].object_id);
        GL_TRY(m.run("store a set member"));
      }
      return get_set_locked("o.id = ?", id, {});
    });
  }

  Result<ObjectSet> get_set(std::int64_t id) override {
    GL_LOCK(db_);
    return get_set_locked("o.id = ?", id, {});
  }

  Result<ObjectSet> find_set(const std::string& name) override {
    GL_LOCK(db_);
    return get_set_locked("o.name = ?", 0, name);
  }

  Result<std::vector<ObjectSet>> list_sets() override {
    GL_LOCK(db_);
    std::vector<std::int64_t> ids;
    {
      GL_OBJ_PREPARE(s, db_, "SELECT id FROM object_sets ORDER BY name");
      for (;;) {
        Result<bool> row = s.step("list object sets");
        if (!row.ok()) return row.error();
        if (!*row) break;
        ids.push_back(s.i64(0));
      }
    }
    std::vector<ObjectSet> out;
    for (std::int64_t id : ids) {
      Result<ObjectSet> set = get_set_locked("o.id = ?", id, {});
      if (!set.ok()) return set.error();
      out.push_back(std::move(*set));
    }
    return out;
  }

  Status delete_set(std::int64_t id) override {
    GL_LOCK(db_);
    return db_.write("delete object set", [&]() -> Status {
      Result<ObjectSet> set = get_set_locked("o.id = ?", id, {});
      if (!set.ok()) return set.error();
      GL_OBJ_PREPARE(u, db_,
                     "SELECT name FROM environments WHERE object_set = ? ORDER BY id LIMIT 1");
      u.bind(1, set->name);
      Result<bool> row = u.step("check object set use");
      if (!row.ok()) return row.error();
      if (*row)
        return make_error("conflict",
                          "object set " + set->name + " is used by environment " + u.text(0));
      GL_OBJ_PREPARE(d, db_, "DELETE FROM object_sets WHERE id = ?");
      d.bind(1, id);
      GL_TRY(d.run("delete object set"));
      return ok_status();
    });
  }

 private:
  Result<LibraryObject> get_locked(std::int64_t id) {
    static const std::string q =
        std::string("SELECT ") + kLibObjCols + " FROM library_objects o WHERE o.id = ?";
    GL_OBJ_PREPARE(s, db_, q.c_str());
    s.bind(1, id);
    Result<bool> row = s.step("read library object");
    if (!row.ok()) return row.error();
    if (!*row)
      return make_error("not_found", "library object " + std::to_string(id) + " does not exist");
    return read_library_object(s);
  }

  // where: "o.id = ?" (bound to id) or "o.name = ?" (bound to name).
  Result<ObjectSet> get_set_locked(const char* where, std::int64_t id, const std::string& name) {
    const bool by_id = std::string_view(where) == "o.id = ?";
    ObjectSet set;
    {
      GL_OBJ_PREPARE(s, db_,
                     by_id ? "SELECT o.id, o.name, o.created_by, o.created_at_ms, o.varied_poses "
                             "FROM object_sets o WHERE o.id = ?"
                           : "SELECT o.id, o.name, o.created_by, o.created_at_ms, o.varied_poses "
                             "FROM object_sets o WHERE o.name = ?");
      if (by_id)
        s.bind(1, id);
      else
        s.bind(1, name);
      Result<bool> row = s.step("read object set");
      if (!row.ok()) return row.error();
      if (!*row)
        return make_error("not_found", by_id
                                           ? "object set " + std::to_string(id) + " does not exist"
                                           : "no object set " + name);
      set.id = s.i64(0);
      set.name = s.text(1);
      set.created_by = s.opt_i64(2);
      set.created_at_ms = s.i64(3);
      set.varied_poses = s.i64(4) != 0;
    }
    GL_OBJ_PREPARE(m, db_,
                   "SELECT m.builtin, m.object_id, o.name, o.version FROM object_set_members m "
                   "LEFT JOIN library_objects o ON o.id = m.object_id WHERE m.set_id = ? ORDER BY "
                   "m.position");
    m.bind(1, set.id);
    for (;;) {
      Result<bool> row = m.step("read set members");
      if (!row.ok()) return row.error();
      if (!*row) break;
      ObjectSetMember mem;
      mem.builtin = m.opt_text(0);
      mem.object_id = m.opt_i64(1);
      if (mem.object_id) {
        mem.object_name = m.text(2);
        mem.object_version = m.i64(3);
      }
      set.members.push_back(std::move(mem));
    }
    return set;
  }

  Db& db_;
};

#undef GL_OBJ_PREPARE

}  // namespace grasplab::storage::detail
