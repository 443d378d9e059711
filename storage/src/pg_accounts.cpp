// PostgreSQL repositories: users and authentication.
#include <string>

#include "pg_repos.hpp"
#include "validate.hpp"

namespace grasplab::storage::detail::pg {
namespace {

Result<User> read_user(Stmt& s) {
  User u;
  u.id = s.i64(0);
  u.email = s.opt_text(1);
  u.username = s.text(2);
  Result<Role> role = parse_role(s.text(3));
  if (!role.ok()) return make_error("corrupt", "stored role is invalid: " + role.error().message);
  u.role = *role;
  u.password_hash = s.opt_text(4);
  u.anonymous = s.i64(5) != 0;
  u.disabled = s.i64(6) != 0;
  u.created_at_ms = s.i64(7);
  return u;
}

Status check_username(const std::string& name) {
  GL_TRY(check_text("username", name, kMinUsername, kMaxUsername));
  for (char c : name)
    if (static_cast<unsigned char>(c) < 0x20 || c == 0x7f)
      return make_error("invalid_argument", "username must not contain control characters",
                        "username");
  return ok_status();
}

Status check_email(const std::optional<std::string>& email) {
  if (!email) return ok_status();
  GL_TRY(check_text("email", *email, 3, kMaxEmail));
  const auto at = email->find('@');
  if (at == std::string::npos || at == 0 || at + 1 == email->size())
    return make_error("invalid_argument", "email must look like name@domain", "email");
  for (char c : *email)
    if (static_cast<unsigned char>(c) <= 0x20 || c == 0x7f)
      return make_error("invalid_argument", "email must not contain spaces or control characters",
                        "email");
  return ok_status();
}

class PgUsers final : public UserRepository {
 public:
  explicit PgUsers(Db& db) : db_(db) {}

  Result<User> create(const NewUser& u) override {
    GL_TRY(check_email(u.email));
    GL_TRY(check_username(u.username));
    GL_TRY(check_opt_text("password_hash", u.password_hash, 1, kMaxPasswordHash));
    GL_LOCK(db_);
    return db_.write("create user", [&]() -> Result<User> {
      PG_PREPARE(s, db_,
                 "INSERT INTO users(email, username, role, password_hash, anonymous, disabled, "
                 "created_at_ms) VALUES(?,?,?,?,?,0,?)");
      s.bind(1, u.email).bind(2, u.username).bind(3, to_string(u.role)).bind(4, u.password_hash);
      s.bind(5, u.anonymous).bind(6, u.created_at_ms);
      if (Status st = s.run("create user"); !st.ok()) {
        Error e = st.error();
        if (e.code == "conflict") {
          e.message = "username or email is already taken";
          e.field = "username";
        }
        return e;
      }
      return get_locked(db_.last_insert_id());
    });
  }

  Result<User> get(std::int64_t id) override {
    GL_LOCK(db_);
    return get_locked(id);
  }

  Result<User> find_by_username(const std::string& username) override {
    GL_LOCK(db_);
    PG_PREPARE(s, db_,
               "SELECT id, email, username, role, password_hash, anonymous, disabled, "
               "created_at_ms FROM users WHERE username = ?");
    s.bind(1, username);
    return one(s, "user '" + username.substr(0, 64) + "'");
  }

  Result<User> find_by_email(const std::string& email) override {
    GL_LOCK(db_);
    PG_PREPARE(s, db_,
               "SELECT id, email, username, role, password_hash, anonymous, disabled, "
               "created_at_ms FROM users WHERE email = ?");
    s.bind(1, email);
    return one(s, "user with that email");
  }

  Status set_password_hash(std::int64_t id, const std::string& hash) override {
    GL_TRY(check_text("password_hash", hash, 1, kMaxPasswordHash));
    return update(id, "UPDATE users SET password_hash = ? WHERE id = ?",
                  [&](Stmt& s) { s.bind(1, hash); });
  }

  Status set_role(std::int64_t id, Role role) override {
    return update(id, "UPDATE users SET role = ? WHERE id = ?",
                  [&](Stmt& s) { s.bind(1, to_string(role)); });
  }

  Status set_disabled(std::int64_t id, bool disabled) override {
    return update(id, "UPDATE users SET disabled = ? WHERE id = ?",
                  [&](Stmt& s) { s.bind(1, disabled); });
  }

  Result<std::vector<User>> list(std::int64_t after_id, std::int64_t limit) override {
    GL_TRY(check_limit(limit));
    GL_LOCK(db_);
    PG_PREPARE(s, db_,
               "SELECT id, email, username, role, password_hash, anonymous, disabled, "
               "created_at_ms FROM users WHERE id > ? ORDER BY id LIMIT ?");
    s.bind(1, after_id).bind(2, limit);
    std::vector<User> out;
    for (;;) {
      Result<bool> row = s.step("list users");
      if (!row.ok()) return row.error();
      if (!*row) break;
      Result<User> u = read_user(s);
      if (!u.ok()) return u.error();
      out.push_back(std::move(*u));
    }
    return out;
  }

  Result<std::int64_t> count() override {
    GL_LOCK(db_);
    PG_PREPARE(s, db_, "SELECT count(*) FROM users");
    Result<bool> row = s.step("count users");
    if (!row.ok()) return row.error();
    return s.i64(0);
  }

 private:
  Result<User> get_locked(std::int64_t id) {
    PG_PREPARE(s, db_,
               "SELECT id, email, username, role, password_hash, anonymous, disabled, "
               "created_at_ms FROM users WHERE id = ?");
    s.bind(1, id);
    return one(s, "user " + std::to_string(id));
  }

  static Result<User> one(Stmt& s, const std::string& what) {
    Result<bool> row = s.step("read user");
    if (!row.ok()) return row.error();
    if (!*row) return not_found(what + " does not exist");
    return read_user(s);
  }

  template <class Bind>
  Status update(std::int64_t id, const char* sql, Bind bind) {
    GL_LOCK(db_);
    return db_.write("update user", [&]() -> Status {
      PG_PREPARE(s, db_, sql);
      bind(s);
      s.bind(2, id);
      GL_TRY(s.run("update user"));
      if (db_.changes() == 0) return not_found("user " + std::to_string(id) + " does not exist");
      return ok_status();
    });
  }

  Db& db_;
};

class PgAuth final : public AuthRepository {
 public:
  explicit PgAuth(Db& db) : db_(db) {}

  Status create_session(const AuthSession& a) override {
    GL_TRY(check_text("token_hash", a.token_hash, 1, kMaxTokenHash));
    GL_TRY(check_text("csrf_secret", a.csrf_secret, 1, kMaxSecret));
    GL_TRY(check_id("user_id", a.user_id));
    if (a.expires_at_ms <= a.created_at_ms)
      return make_error("invalid_argument", "expires_at_ms must be after created_at_ms",
                        "expires_at_ms");
    GL_LOCK(db_);
    return db_.write("create auth session", [&]() -> Status {
      PG_PREPARE(s, db_,
                 "INSERT INTO auth_sessions(token_hash, user_id, created_at_ms, expires_at_ms, "
                 "csrf_secret) VALUES(?,?,?,?,?)");
      s.bind(1, a.token_hash).bind(2, a.user_id).bind(3, a.created_at_ms);
      s.bind(4, a.expires_at_ms).bind(5, a.csrf_secret);
      return s.run("create auth session");
    });
  }

  Result<AuthSession> find_session(const std::string& token_hash, std::int64_t now_ms) override {
    GL_LOCK(db_);
    PG_PREPARE(s, db_,
               "SELECT token_hash, user_id, created_at_ms, expires_at_ms, csrf_secret "
               "FROM auth_sessions WHERE token_hash = ? AND expires_at_ms > ?");
    s.bind(1, token_hash).bind(2, now_ms);
    Result<bool> row = s.step("find auth session");
    if (!row.ok()) return row.error();
    if (!*row) return not_found("no valid session for this token");
    AuthSession a;
    a.token_hash = s.text(0);
    a.user_id = s.i64(1);
    a.created_at_ms = s.i64(2);
    a.expires_at_ms = s.i64(3);
    a.csrf_secret = s.text(4);
    return a;
  }

  Status extend_session(const std::string& token_hash, std::int64_t expires_at_ms) override {
    GL_LOCK(db_);
    return db_.write("extend auth session", [&]() -> Status {
      PG_PREPARE(s, db_, "UPDATE auth_sessions SET expires_at_ms = ? WHERE token_hash = ?");
      s.bind(1, expires_at_ms).bind(2, token_hash);
      GL_TRY(s.run("extend auth session"));
      if (db_.changes() == 0) return not_found("no session for this token");
      return ok_status();
    });
  }

  Status delete_session(const std::string& token_hash) override {
    GL_LOCK(db_);
    return db_.write("delete auth session", [&]() -> Status {
      PG_PREPARE(s, db_, "DELETE FROM auth_sessions WHERE token_hash = ?");
      s.bind(1, token_hash);
      return s.run("delete auth session");
    });
  }

  Result<std::int64_t> delete_sessions_of_user(std::int64_t user_id) override {
    GL_LOCK(db_);
    return db_.write("delete sessions of user", [&]() -> Result<std::int64_t> {
      PG_PREPARE(s, db_, "DELETE FROM auth_sessions WHERE user_id = ?");
      s.bind(1, user_id);
      GL_TRY(s.run("delete sessions of user"));
      return db_.changes();
    });
  }

  Result<std::int64_t> purge_expired(std::int64_t now_ms) override {
    GL_LOCK(db_);
    return db_.write("purge expired tokens", [&]() -> Result<std::int64_t> {
      std::int64_t n = 0;
      {
        PG_PREPARE(s, db_, "DELETE FROM auth_sessions WHERE expires_at_ms <= ?");
        s.bind(1, now_ms);
        GL_TRY(s.run("purge auth sessions"));
        n += db_.changes();
      }
      PG_PREPARE(s, db_, "DELETE FROM password_resets WHERE expires_at_ms <= ?");
      s.bind(1, now_ms);
      GL_TRY(s.run("purge reset tokens"));
      return n + db_.changes();
    });
  }

  Status create_reset_token(const PasswordResetToken& t) override {
    GL_TRY(check_text("token_hash", t.token_hash, 1, kMaxTokenHash));
    GL_TRY(check_id("user_id", t.user_id));
    if (t.expires_at_ms <= t.created_at_ms)
      return make_error("invalid_argument", "expires_at_ms must be after created_at_ms",
                        "expires_at_ms");
    GL_LOCK(db_);
    return db_.write("create reset token", [&]() -> Status {
      PG_PREPARE(s, db_,
                 "INSERT INTO password_resets(token_hash, user_id, created_at_ms, expires_at_ms, "
                 "used_at_ms) VALUES(?,?,?,?,NULL)");
      s.bind(1, t.token_hash).bind(2, t.user_id).bind(3, t.created_at_ms).bind(4, t.expires_at_ms);
      return s.run("create reset token");
    });
  }

  Result<std::int64_t> consume_reset_token(const std::string& token_hash,
                                           std::int64_t now_ms) override {
    GL_LOCK(db_);
    return db_.write("consume reset token", [&]() -> Result<std::int64_t> {
      PG_PREPARE(s, db_,
                 "SELECT user_id, expires_at_ms, used_at_ms FROM password_resets "
                 "WHERE token_hash = ?");
      s.bind(1, token_hash);
      Result<bool> row = s.step("read reset token");
      if (!row.ok()) return row.error();
      if (!*row) return not_found("reset token does not exist");
      const std::int64_t user = s.i64(0);
      const std::int64_t expires = s.i64(1);
      const bool used = !s.is_null(2);
      if (used) return make_error("conflict", "reset token was already used", "token");
      if (expires <= now_ms) return not_found("reset token has expired");
      PG_PREPARE(u, db_,
                 "UPDATE password_resets SET used_at_ms = ? WHERE token_hash = ? AND used_at_ms "
                 "IS NULL");
      u.bind(1, now_ms).bind(2, token_hash);
      GL_TRY(u.run("consume reset token"));
      if (db_.changes() != 1)
        return make_error("conflict", "reset token was already used", "token");
      return user;
    });
  }

  Result<std::int64_t> check_reset_token(const std::string& token_hash,
                                         std::int64_t now_ms) override {
    GL_LOCK(db_);
    PG_PREPARE(s, db_,
               "SELECT user_id, expires_at_ms, used_at_ms FROM password_resets "
               "WHERE token_hash = ?");
    s.bind(1, token_hash);
    Result<bool> row = s.step("read reset token");
    if (!row.ok()) return row.error();
    if (!*row) return not_found("reset token does not exist");
    if (!s.is_null(2)) return make_error("conflict", "reset token was already used", "token");
    if (s.i64(1) <= now_ms) return not_found("reset token has expired");
    return s.i64(0);
  }

 private:
  Db& db_;
};

}  // namespace

std::unique_ptr<UserRepository> make_user_repository(Db& db) {
  return std::make_unique<PgUsers>(db);
}
std::unique_ptr<AuthRepository> make_auth_repository(Db& db) {
  return std::make_unique<PgAuth>(db);
}

}  // namespace grasplab::storage::detail::pg
