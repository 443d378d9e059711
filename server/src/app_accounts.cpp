// Account routes: registration, login/logout, password change and reset,
// admin user management. Passwords: argon2id (libsodium); session and reset
// tokens: 32 random bytes, only their SHA-256 digest is stored.
#include <algorithm>
#include <cctype>
#include <functional>
#include <optional>

#include "app_impl.hpp"
#include "grasplab/storage/pg_store.hpp"
#include "grasplab/storage/sqlite_store.hpp"

namespace grasplab::server {

namespace {

std::string lower(std::string s) {
  for (auto& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return s;
}

// Starts a login session for the user; returns the reply with the cookie.
HttpResponse start_session(RequestContext& ctx, const storage::User& u, int status,
                           json extra = json::object()) {
  const std::string token = random_token(32);
  const std::string csrf = csrf_token_for(token);
  const std::int64_t now = ctx.now_ms();
  storage::AuthSession s;
  s.token_hash = token_digest(token);
  s.user_id = u.id;
  s.created_at_ms = now;
  s.expires_at_ms = now + ctx.app.config.session_ttl_s * 1000;
  s.csrf_secret = token_digest(csrf);
  if (auto st = ctx.db().auth().create_session(s); !st) return error_reply(st.error());
  extra["user"] = user_json(u);
  extra["csrf_token"] = csrf;
  extra["expires_at_ms"] = s.expires_at_ms;
  auto res = json_reply(status, extra);
  res.headers.emplace_back(
      "Set-Cookie", ctx.app.session_cookie(token, ctx.app.config.session_ttl_s, ctx.req.tls));
  return res;
}

Result<std::string> checked_password(const JsonBody& b, const char* field) {
  auto p = b.string(field, kMinPasswordBytes, kMaxPasswordBytes, true);
  if (!p) return p.error();
  return std::move(**p);
}

// Runs `job` (a password hash or verify) on the hashing pool, never on
// this handler thread alone. The reply to send when it could not run (503
// busy: the pool and its queue are full), else nullopt.
std::optional<HttpResponse> on_hash_pool(RequestContext& ctx, std::function<void()> job) {
  Status st = ctx.app.hash_pool->run(std::move(job));
  if (st) return std::nullopt;
  ctx.app.metrics.add("grasplab_password_hashes_refused_total", "");
  auto r = error_reply(503, st.error().code, st.error().message, "");
  r.set_header("Retry-After", "2");
  return r;
}

// Hashes `password` on the pool: the hash, or the reply to send instead.
Result<std::string> hash_on_pool(RequestContext& ctx, const std::string& password,
                                 std::optional<HttpResponse>& refused) {
  Result<std::string> hash = make_error("internal", "not hashed", "password");
  refused = on_hash_pool(ctx, [&] { hash = ctx.app.hasher->hash(password); });
  return hash;
}

HttpResponse too_many(std::int64_t wait_s, const std::string& what, const std::string& field) {
  auto r =
      error_reply(429, "rate_limited",
                  "too many " + what + "; try again in " + std::to_string(wait_s) + " s", field);
  r.set_header("Retry-After", std::to_string(wait_s));
  return r;
}

// The per-IP limit of the unauthenticated routes that hash (register,
// reset): reserves one attempt of the client's address, or the 429 reply.
std::optional<HttpResponse> reserve_hashing_attempt(RequestContext& ctx, const std::string& field) {
  const std::int64_t wait = ctx.app.hashing_ip_limiter->try_reserve(ctx.req.remote_address);
  if (wait <= 0) return std::nullopt;
  ctx.app.metrics.add("grasplab_hashing_rate_limited_total", "");
  return too_many(wait, "attempts from this address", field);
}

Status check_email(const std::optional<std::string>& email) {
  if (email && email->find('@') == std::string::npos)
    return make_error("invalid_argument", "email must contain '@'", "email");
  return ok_status();
}

HttpResponse handle_register(RequestContext& ctx) {
  if (!ctx.app.config.registration_open)
    return error_reply(403, "forbidden", "registration is closed on this server", "");
  TRY_ASSIGN(b, JsonBody::parse(ctx.req.body, {"username", "email", "password"}));
  TRY_ASSIGN(username, b.string("username", storage::kMinUsername, storage::kMaxUsername, true));
  TRY_ASSIGN(email, b.string("email", 3, storage::kMaxEmail));
  TRY_ASSIGN(password, checked_password(b, "password"));
  if (auto st = check_email(email); !st) return error_reply(st.error());
  if (auto limited = reserve_hashing_attempt(ctx, "username")) return std::move(*limited);
  std::optional<HttpResponse> refused;
  Result<std::string> hashed = hash_on_pool(ctx, password, refused);
  if (refused) {
    ctx.app.hashing_ip_limiter->release(ctx.req.remote_address);  // nothing was tried
    return std::move(*refused);
  }
  TRY_ASSIGN(hash, std::move(hashed));
  storage::NewUser nu;
  nu.username = *username;
  nu.email = email;
  nu.role = storage::Role::participant;
  nu.password_hash = hash;
  nu.created_at_ms = ctx.now_ms();
  TRY_ASSIGN(u, ctx.db().users().create(nu));
  return json_reply(201, {{"user", user_json(u)}});
}

HttpResponse handle_login(RequestContext& ctx) {
  TRY_ASSIGN(b, JsonBody::parse(ctx.req.body, {"username", "password"}));
  TRY_ASSIGN(username, b.string("username", 1, storage::kMaxEmail, true));
  auto pw = b.string("password", 1, kMaxPasswordBytes, true);
  if (!pw) return error_reply(pw.error());
  const std::string& password = **pw;

  // Rate limits first, so a locked account costs no hashing. Each attempt
  // reserves its place in both windows atomically before it hashes, so
  // parallel attempts cannot pass the limit together; a reservation is a
  // failed attempt unless the password turns out right (or nothing was
  // checked: a busy pool, a database error).
  auto& acct = *ctx.app.login_account_limiter;
  auto& by_ip = *ctx.app.login_ip_limiter;
  const std::string acct_key = lower(*username);
  const std::string ip_key = ctx.req.remote_address;
  std::int64_t wait = acct.try_reserve(acct_key);
  if (wait == 0) {
    wait = by_ip.try_reserve(ip_key);
    if (wait > 0) acct.release(acct_key);
  }
  if (wait > 0) {
    ctx.app.metrics.add("grasplab_logins_total", "result=\"rate_limited\"");
    return too_many(wait, "failed sign-ins", "username");
  }
  const auto unreserve = [&] {
    acct.release(acct_key);
    by_ip.release(ip_key);
  };

  auto& users = ctx.db().users();
  auto u = users.find_by_username(*username);
  if (!u && u.error().code == "not_found" && username->find('@') != std::string::npos)
    u = users.find_by_email(*username);
  if (!u && u.error().code != "not_found") {
    unreserve();
    return error_reply(u.error());
  }

  bool good = false;
  const bool real = u && u->password_hash && !u->disabled;
  if (auto refused = on_hash_pool(ctx, [&] {
        if (real)
          good = ctx.app.hasher->verify(*u->password_hash, password);
        else
          ctx.app.hasher->dummy_verify(password);  // same cost as a real check
      })) {
    unreserve();
    return std::move(*refused);
  }
  if (!good) {
    ctx.app.metrics.add("grasplab_logins_total", "result=\"failed\"");
    return error_reply(401, "invalid_credentials", "unknown user or wrong password", "password");
  }
  acct.reset(acct_key);
  by_ip.release(ip_key);
  ctx.app.metrics.add("grasplab_logins_total", "result=\"ok\"");
  // upgrade hashes made with other costs (skipped when the pool is busy)
  if (ctx.app.hasher->needs_rehash(*u->password_hash)) {
    std::optional<HttpResponse> refused;
    Result<std::string> h = hash_on_pool(ctx, password, refused);
    if (!refused && h.ok()) (void)users.set_password_hash(u->id, h.value());
  }
  return start_session(ctx, u.value(), 200);
}

HttpResponse handle_logout(RequestContext& ctx) {
  if (auto st = ctx.db().auth().delete_session(ctx.who->token_hash); !st)
    return error_reply(st.error());
  auto res = json_reply(200, {{"status", "signed_out"}});
  res.headers.emplace_back("Set-Cookie", ctx.app.session_cookie("", 0, ctx.req.tls));
  return res;
}

HttpResponse handle_me(RequestContext& ctx) {
  return json_reply(200, {{"user", user_json(ctx.who->user)},
                          {"csrf_token", csrf_token_for(ctx.who->session_token)}});
}

HttpResponse handle_change_password(RequestContext& ctx) {
  TRY_ASSIGN(b, JsonBody::parse(ctx.req.body, {"current_password", "new_password"}));
  auto cur = b.string("current_password", 1, kMaxPasswordBytes, true);
  if (!cur) return error_reply(cur.error());
  TRY_ASSIGN(next, checked_password(b, "new_password"));
  const auto& u = ctx.who->user;
  bool current_ok = false;
  if (auto refused = on_hash_pool(ctx, [&] {
        current_ok = u.password_hash && ctx.app.hasher->verify(*u.password_hash, **cur);
      }))
    return std::move(*refused);
  if (!current_ok)
    return error_reply(403, "forbidden", "current password is wrong", "current_password");
  std::optional<HttpResponse> refused;
  Result<std::string> hashed = hash_on_pool(ctx, next, refused);
  if (refused) return std::move(*refused);
  TRY_ASSIGN(hash, std::move(hashed));
  if (auto st = ctx.db().users().set_password_hash(u.id, hash); !st) return error_reply(st.error());
  // every other session of the account ends; this one is replaced
  if (auto n = ctx.db().auth().delete_sessions_of_user(u.id); !n) return error_reply(n.error());
  return start_session(ctx, u, 200, {{"status", "password_changed"}});
}

// Creates a reset token for the user; returns the raw token.
Result<std::pair<std::string, std::int64_t>> new_reset_token(RequestContext& ctx,
                                                             std::int64_t user_id) {
  const std::string token = random_token(32);
  storage::PasswordResetToken t;
  t.token_hash = token_digest(token);
  t.user_id = user_id;
  t.created_at_ms = ctx.now_ms();
  t.expires_at_ms = t.created_at_ms + ctx.app.config.reset_token_ttl_s * 1000;
  if (auto st = ctx.db().auth().create_reset_token(t); !st) return st.error();
  return std::make_pair(token, t.expires_at_ms);
}

HttpResponse handle_reset_request(RequestContext& ctx) {
  TRY_ASSIGN(b, JsonBody::parse(ctx.req.body, {"username"}));
  TRY_ASSIGN(username, b.string("username", 1, storage::kMaxEmail, true));
  auto& users = ctx.db().users();
  auto u = users.find_by_username(*username);
  if (!u && username->find('@') != std::string::npos) u = users.find_by_email(*username);
  // There is no mail server: the token goes to the server log for the
  // operator. The answer is the same whether or not the account exists.
  if (u && !u->anonymous) {
    auto t = new_reset_token(ctx, u->id);
    if (!t) return error_reply(t.error());
    ctx.app.log("password reset requested for user " + std::to_string(u->id) + " (" + u->username +
                "): token " + t->first + " (valid until " + std::to_string(t->second) + " ms)");
  }
  return json_reply(202, {{"status", "accepted"}});
}

HttpResponse handle_reset(RequestContext& ctx) {
  TRY_ASSIGN(b, JsonBody::parse(ctx.req.body, {"token", "new_password"}));
  TRY_ASSIGN(token, b.string("token", 1, 128, true));
  TRY_ASSIGN(next, checked_password(b, "new_password"));
  // every attempt counts against the client's address (token guessing)
  if (auto limited = reserve_hashing_attempt(ctx, "token")) return std::move(*limited);
  const auto token_reply = [](const Error& e) {
    if (e.code == "not_found")
      return error_reply(404, "not_found", "reset token unknown or expired", "token");
    if (e.code == "conflict")
      return error_reply(409, "conflict", "reset token already used", "token");
    return error_reply(e);
  };
  // the token first: an unknown, expired or used one costs no hashing
  const std::string digest = token_digest(*token);
  if (auto known = ctx.db().auth().check_reset_token(digest, ctx.now_ms()); !known)
    return token_reply(known.error());
  std::optional<HttpResponse> refused;
  Result<std::string> hashed = hash_on_pool(ctx, next, refused);
  if (refused) {
    ctx.app.hashing_ip_limiter->release(ctx.req.remote_address);  // the token stays usable
    return std::move(*refused);
  }
  TRY_ASSIGN(hash, std::move(hashed));
  // single use: a parallel reset with the same token that won gets 409 here
  auto uid = ctx.db().auth().consume_reset_token(digest, ctx.now_ms());
  if (!uid) return token_reply(uid.error());
  if (auto st = ctx.db().users().set_password_hash(*uid, hash); !st) return error_reply(st.error());
  if (auto n = ctx.db().auth().delete_sessions_of_user(*uid); !n) return error_reply(n.error());
  return json_reply(200, {{"status", "password_reset"}});
}

HttpResponse handle_admin_list_users(RequestContext& ctx) {
  std::int64_t after = 0, limit = 100;
  if (auto a = ctx.req.query_param("after_id")) {
    auto v = parse_id(*a, "after_id");
    if (!v)
      return error_reply(400, "bad_request", "after_id must be a positive integer", "after_id");
    after = *v;
  }
  if (auto l = ctx.req.query_param("limit")) {
    auto v = parse_id(*l, "limit");
    if (!v || *v > 1000)
      return error_reply(422, "out_of_range", "limit must be in [1, 1000]", "limit");
    limit = *v;
  }
  TRY_ASSIGN(list, ctx.db().users().list(after, limit));
  json arr = json::array();
  for (const auto& u : list) arr.push_back(user_json(u));
  return json_reply(200, {{"users", arr}});
}

HttpResponse handle_admin_create_user(RequestContext& ctx) {
  TRY_ASSIGN(b, JsonBody::parse(ctx.req.body, {"username", "email", "password", "role"}));
  TRY_ASSIGN(username, b.string("username", storage::kMinUsername, storage::kMaxUsername, true));
  TRY_ASSIGN(email, b.string("email", 3, storage::kMaxEmail));
  TRY_ASSIGN(password, checked_password(b, "password"));
  auto role_field = b.string("role", 1, 32, true);
  if (!role_field) return error_reply(role_field.error());
  const std::string role_s = role_field.value().value_or(std::string());
  TRY_ASSIGN(role, storage::parse_role(role_s));
  if (auto st = check_email(email); !st) return error_reply(st.error());
  std::optional<HttpResponse> refused;
  Result<std::string> hashed = hash_on_pool(ctx, password, refused);
  if (refused) return std::move(*refused);
  TRY_ASSIGN(hash, std::move(hashed));
  storage::NewUser nu;
  nu.username = *username;
  nu.email = email;
  nu.role = role;
  nu.password_hash = hash;
  nu.created_at_ms = ctx.now_ms();
  TRY_ASSIGN(u, ctx.db().users().create(nu));
  return json_reply(201, {{"user", user_json(u)}});
}

HttpResponse handle_admin_patch_user(RequestContext& ctx) {
  TRY_ASSIGN(id, ctx.id("id"));
  TRY_ASSIGN(b, JsonBody::parse(ctx.req.body, {"role", "disabled"}));
  TRY_ASSIGN(role_s, b.string("role", 1, 32));
  TRY_ASSIGN(disabled, b.boolean("disabled"));
  std::optional<storage::Role> role;
  if (role_s) {
    TRY_ASSIGN(r, storage::parse_role(*role_s));
    role = r;
  }
  if (id == ctx.who->user.id &&
      ((role && *role != storage::Role::admin) || (disabled && *disabled)))
    return error_reply(409, "conflict", "an admin cannot demote or disable themselves", "id");
  TRY_ASSIGN(existing, ctx.db().users().get(id));
  auto& db = ctx.db();
  auto st = db.transaction([&]() -> Status {
    if (role) {
      if (auto s = db.users().set_role(id, *role); !s) return s;
    }
    if (disabled) {
      if (auto s = db.users().set_disabled(id, *disabled); !s) return s;
    }
    // a changed role or a disabled account signs out everywhere
    if (role || (disabled && *disabled)) {
      if (auto n = db.auth().delete_sessions_of_user(id); !n) return n.error();
    }
    return ok_status();
  });
  if (!st) return error_reply(st.error());
  TRY_ASSIGN(u, ctx.db().users().get(id));
  return json_reply(200, {{"user", user_json(u)}});
}

HttpResponse handle_admin_reset_token(RequestContext& ctx) {
  TRY_ASSIGN(id, ctx.id("id"));
  TRY_ASSIGN(b, JsonBody::parse(ctx.req.body, {}));
  (void)b;
  TRY_ASSIGN(u, ctx.db().users().get(id));
  TRY_ASSIGN(t, new_reset_token(ctx, u.id));
  return json_reply(201, {{"token", t.first}, {"expires_at_ms", t.second}, {"user_id", u.id}});
}

}  // namespace

void register_account_routes(App::Impl& app) {
  auto& r = app.router;
  r.add("POST", "/api/auth/register", Access::public_, "create a participant account",
        handle_register);
  r.add("POST", "/api/auth/login", Access::public_, "sign in; sets the session cookie",
        handle_login);
  r.add("POST", "/api/auth/logout", Access::authenticated, "sign out", handle_logout);
  r.add("GET", "/api/auth/me", Access::authenticated, "the signed-in account and CSRF token",
        handle_me);
  r.add("POST", "/api/auth/password", Access::authenticated, "change the password",
        handle_change_password);
  r.add("POST", "/api/auth/reset-request", Access::public_,
        "request a password reset token (written to the server log)", handle_reset_request);
  r.add("POST", "/api/auth/reset", Access::public_, "set a new password with a reset token",
        handle_reset);
  r.add("GET", "/api/admin/users", Access::admin, "list accounts", handle_admin_list_users);
  r.add("POST", "/api/admin/users", Access::admin, "create an account with any role",
        handle_admin_create_user);
  r.add("PATCH", "/api/admin/users/{id}", Access::admin, "change role / disable an account",
        handle_admin_patch_user);
  r.add("POST", "/api/admin/users/{id}/reset-token", Access::admin,
        "create a password reset token for an account", handle_admin_reset_token);
}

Result<std::int64_t> create_user_in_db(const std::string& db_path, const std::string& username,
                                       const std::string& email, const std::string& role_s,
                                       const std::string& password, KdfStrength kdf) {
  if (auto st = init_security(); !st) return st.error();
  if (password.size() < kMinPasswordBytes || password.size() > kMaxPasswordBytes)
    return make_error("out_of_range", "password must be 8..1024 bytes long", "password");
  if (!email.empty() && email.find('@') == std::string::npos)
    return make_error("invalid_argument", "email must contain '@'", "email");
  auto role = storage::parse_role(role_s);
  if (!role) return role.error();
  auto store = storage::open_store(db_path);
  if (!store) return store.error();
  PasswordHasher hasher(kdf);
  auto hash = hasher.hash(password);
  if (!hash) return hash.error();
  storage::NewUser nu;
  nu.username = username;
  if (!email.empty()) nu.email = email;
  nu.role = *role;
  nu.password_hash = *hash;
  nu.created_at_ms = SystemClock().now_ms();
  auto u = (*store)->users().create(nu);
  if (!u) return u.error();
  return u->id;
}

}  // namespace grasplab::server
