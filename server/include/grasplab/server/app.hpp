// App: the JSON API, accounts and study management behind one request
// handler (HttpResponse handle(const HttpRequest&)), independent of the
// network layer. Every request goes through one route table where each
// route declares its access rule (route_info.hpp); the rule, the CSRF and
// Origin checks and the JSON error model are applied in one place.
//
// Threading: handle() is called concurrently from the HttpServer's handler
// threads. Each call checks out one of `db_connections` storage connections
// (a Store per connection, SQLite WAL), so requests never share a
// connection and never run on the I/O threads. Shared in-memory state (rate
// limiters, environment pool, metrics) is internally synchronised.
#pragma once

#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "grasplab/core/clock.hpp"
#include "grasplab/core/result.hpp"
#include "grasplab/server/environment_pool.hpp"
#include "grasplab/server/http_types.hpp"
#include "grasplab/server/metrics.hpp"
#include "grasplab/server/rate_limiter.hpp"
#include "grasplab/server/route_info.hpp"
#include "grasplab/server/security.hpp"
#include "grasplab/storage/records.hpp"

namespace grasplab::storage {
class Store;
}

namespace grasplab::server {

inline constexpr const char* kSessionCookie = "grasplab_session";

struct AppConfig {
  std::string db_path;   // SQLite file (created and migrated when missing)
  std::string web_root;  // static files; empty = none
  // Origins allowed on state-changing requests ("https://lab.example.org").
  // Empty = same origin as the request's Host header (http or https).
  std::vector<std::string> allowed_origins;
  KdfStrength kdf = KdfStrength::interactive;  // `min` only in tests/benchmarks
  std::int64_t session_ttl_s = 12 * 3600;      // login session lifetime [60, 30 days]
  std::int64_t reset_token_ttl_s = 3600;       // password reset token lifetime [60, 7 days]
  bool registration_open = true;               // POST /api/auth/register allowed
  bool secure_cookies = false;  // add Secure even without built-in TLS (behind a TLS proxy)
  RateLimit login_per_account{5, 15 * 60 * 1000};  // failed logins per account name
  RateLimit login_per_ip{30, 15 * 60 * 1000};      // failed logins per client IP
  // Unauthenticated routes that hash (register, reset): every attempt per
  // client IP, refused 429 with Retry-After beyond it.
  RateLimit hashing_per_ip{20, 10 * 60 * 1000};
  // Password hashing runs on its own pool: hash_threads [1, 16] at once,
  // hash_queue [0, 256] more waiting, beyond that 503 `busy`. At most
  // hashing_handler_threads() HTTP handler threads ever wait for it: keep
  // the handler pool larger (serve and LabServer add what is missing).
  int hash_threads = 2;
  int hash_queue = 4;
  // Walk-in queue liveness [5, 3600] s: a waiting entry whose participant
  // stopped polling (GET /api/queue/{id}) for this long leaves the queue,
  // and an environment handed to it but not entered returns at once. An
  // entry from before a restart counts as polled at the start.
  std::int64_t queue_liveness_s = 20;
  // Tests only: runs on the hashing thread before each hash (holds the
  // pool to show what the server does while it is saturated). Null = none.
  std::function<void()> before_hash;
  int db_connections = 4;        // [1, 64]; use >= handler threads
  bool db_sync_full = true;      // fsync at every commit (false: survive kill -9 only)
  const Clock* clock = nullptr;  // null = system clock; must outlive the App
  // Server log (password reset tokens, startup notes). Null = stderr.
  std::function<void(const std::string&)> log;
};

// HTTP handler threads that can wait for password hashing at once (the
// pool's threads and its queue); the handler pool needs more than that.
inline int hashing_handler_threads(const AppConfig& c) {
  return c.hash_threads + c.hash_queue;
}

// What the object library routes (/api/objects, /api/object-sets) and the
// import of recorded demonstrations need from the simulator and learning side: the mesh importer
// and the scene checks. The HTTP library does not link the simulator; the live lab (server/lab)
// installs these with App::set_object_services. Without them those routes answer 503 `unavailable`.
struct ObjectIntakeReply {
  storage::NewLibraryObject object;   // name, files, properties, previews; created_* unset
  std::vector<std::string> problems;  // why it cannot be used as it rests (may be empty)
};
struct ObjectSetCheck {
  std::vector<std::string> objects;   // scene object names, in placement order
  std::vector<std::string> problems;  // per object, "name: reason" (may be empty)
};
// What POST /api/demonstrations/import reports (trials::ImportReport).
struct DemonstrationImportReply {
  std::size_t files = 0, imported = 0, would_import = 0;
  std::vector<std::pair<std::string, std::string>> rejected;  // file, reason
  std::int64_t study_id = 0;
  std::string study_name;
  std::vector<std::pair<std::string, int>> per_label;
  bool stored = false;
};
struct ObjectServices {
  // Validates the files of an upload with the importer (every error names
  // the file as uploaded and the field) and renders the preview turntable.
  // description_file empty = the only top-level .json.
  std::function<Result<ObjectIntakeReply>(const std::vector<storage::ObjectFile>& files,
                                          const std::string& description_file)>
      intake;
  // Resolves an environment's object_set value -- "default", "property",
  // "all", a comma-separated list of catalog names, or the name of a library
  // object set -- loading every library member. invalid_argument (field
  // "object_set") when it does not resolve or two objects share a name.
  std::function<Result<ObjectSetCheck>(storage::Store& db, const std::string& object_set)>
      check_set;
  // Imports recorded demonstrations (PCD + JSON per demonstration,
  // docs/import.md) from the files of an upload into the study `study` (an
  // id, or a name created when missing).
  std::function<Result<DemonstrationImportReply>(
      storage::Store& db, const std::vector<storage::ObjectFile>& files, const std::string& study,
      bool skip_bad, bool dry_run, std::int64_t now_ms)>
      import_demonstrations;
  std::vector<std::string> builtin_objects;  // catalog names a set may list
  std::vector<std::string> builtin_sets;     // "default", "property", "all"
};

class App {
 public:
  // Opens the database, loads environments into the pool, builds the route
  // table. Errors: invalid_argument (config field named), storage errors.
  static Result<std::unique_ptr<App>> create(AppConfig config);
  ~App();
  App(const App&) = delete;
  App& operator=(const App&) = delete;

  // Thread-safe; never throws (a handler exception becomes a 500 JSON error).
  HttpResponse handle(const HttpRequest& req);

  // For the WebSocket upgrade of /ws (issue 4): who is connecting. Accepts
  // the session cookie or `Authorization: Bearer <session token>`; refuses
  // a disallowed Origin. Errors: unauthenticated (401), bad_origin (403),
  // busy/io_error (503).
  struct UpgradeIdentity {
    std::int64_t user_id = 0;
    std::string username;
    std::string role;  // participant | researcher | admin
    bool anonymous = false;
  };
  Result<UpgradeIdentity> authenticate_upgrade(const HttpRequest& req);

  // ---- live sessions (server/lab/) ----
  // Called at the start of every participant session's end (slot or
  // length over, participant finished, researcher ended it): ends the live
  // part if there is one and returns the completion code it showed the
  // participant, which then becomes the stored one. Set before serving.
  using LiveSessionEnder =
      std::function<std::optional<std::string>(std::int64_t session_id, bool aborted)>;
  void set_live_session_ender(LiveSessionEnder ender);
  // The object library's importer and scene checks (see ObjectServices).
  // Set before serving.
  void set_object_services(ObjectServices services);
  // Ends an active participant session whose live part already ended (the
  // slot ran out on the environment worker): stores the completion code,
  // puts it on the session's one-time link, frees the environment for the
  // next participant (queue). Ok when it had ended already.
  Status finish_participant_session(std::int64_t session_id, const std::string& completion_code,
                                    bool aborted);
  // When a participant session must end: its slot's end, else its start +
  // the study's session length (Clock ms).
  Result<std::int64_t> participant_session_deadline(std::int64_t session_id);

  // The POST paths whose bodies are uploads (HttpServerOptions::upload_paths).
  static std::vector<std::string> upload_paths() {
    return {"/api/objects", "/api/demonstrations/import"};
  }

  // The route table: every route with its declared access rule.
  std::vector<RouteInfo> routes() const;
  Metrics& metrics();
  EnvironmentPool& environments();
  const AppConfig& config() const;

  struct Impl;

 private:
  explicit App(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

// Creates an account directly in the database (the `grasplab admin
// create-user` command: the first admin). role: participant|researcher|admin.
// Errors: invalid_argument (field named), conflict (name/email taken).
Result<std::int64_t> create_user_in_db(const std::string& db_path, const std::string& username,
                                       const std::string& email, const std::string& role,
                                       const std::string& password, KdfStrength kdf);

}  // namespace grasplab::server
