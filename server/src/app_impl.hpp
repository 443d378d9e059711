// Internals of App shared by app.cpp (dispatch, auth, CSRF), app_accounts.cpp
// and app_studies.cpp (route handlers).
#pragma once

#include <condition_variable>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <vector>

#include "grasplab/server/app.hpp"
#include "grasplab/storage/store.hpp"
#include "hash_pool.hpp"
#include "json_util.hpp"
#include "router.hpp"
#include "static_files.hpp"

namespace grasplab::server {

// A fixed set of Store connections; acquire() blocks until one is free.
class StorePool {
 public:
  void add(std::unique_ptr<storage::Store> s);
  class Lease {
   public:
    Lease(StorePool& pool, std::unique_ptr<storage::Store> s) : pool_(&pool), s_(std::move(s)) {}
    Lease(Lease&& o) noexcept : pool_(o.pool_), s_(std::move(o.s_)) {}
    Lease& operator=(Lease&&) = delete;
    ~Lease() {
      if (s_) pool_->put_back(std::move(s_));
    }
    storage::Store& operator*() { return *s_; }
    storage::Store* operator->() { return s_.get(); }

   private:
    StorePool* pool_;
    std::unique_ptr<storage::Store> s_;
  };
  Lease acquire();

 private:
  void put_back(std::unique_ptr<storage::Store> s);
  std::mutex mu_;
  std::condition_variable cv_;
  std::vector<std::unique_ptr<storage::Store>> free_;
};

// The signed-in account of a request, if any.
struct Identity {
  storage::User user;
  std::string session_token;  // raw cookie value (never stored)
  std::string token_hash;
};

struct RequestContext {
  const HttpRequest& req;
  std::map<std::string, std::string> params;
  std::optional<Identity> who;
  App::Impl& app;
  StorePool::Lease* db_lease = nullptr;
  storage::Store& db() { return **db_lease; }
  std::int64_t now_ms() const;
  // Path parameter `name` as a positive id (not_found otherwise).
  Result<std::int64_t> id(const std::string& name) const { return parse_id(params.at(name), name); }
};

struct App::Impl {
  AppConfig config;
  SystemClock system_clock;
  const Clock* clock = nullptr;
  StorePool stores;
  Router router;
  Metrics metrics;
  EnvironmentPool environments;
  std::unique_ptr<PasswordHasher> hasher;
  std::unique_ptr<RateLimiter> login_account_limiter;
  std::unique_ptr<RateLimiter> login_ip_limiter;
  std::unique_ptr<RateLimiter> hashing_ip_limiter;  // register + reset per client IP
  std::unique_ptr<HashPool> hash_pool;              // every password hash and verify
  std::unique_ptr<StaticFiles> static_files;
  // serialises queue hand-offs (pool + storage assign_next)
  std::mutex queue_mu;
  // Walk-in queue liveness (under queue_mu): per user, the queue entry this
  // process last saw them poll and when (Clock ms). Entries not in it were
  // last seen at started_at_ms (from before a restart).
  struct QueueSeen {
    std::int64_t entry_id = 0;
    std::int64_t at_ms = 0;
  };
  std::map<std::int64_t, QueueSeen> queue_seen;
  std::int64_t started_at_ms = 0;
  void queue_touch(std::int64_t user_id, std::int64_t entry_id);
  void queue_forget(std::int64_t user_id);
  App::LiveSessionEnder live_session_ender;  // set once before serving
  ObjectServices object_services;            // set once before serving (live lab)

  void log(const std::string& line) const;
  std::string session_cookie(const std::string& token, std::int64_t max_age_s, bool tls) const;
  // Ends the participant session `session_id` (if active), frees its
  // environment, gives out the next queued participant the environment.
  void release_environment(storage::Store& db, std::int64_t environment_id);
  // Hands free environments to waiting queue entries (oldest first), after
  // expiring entries and reservations whose participant stopped polling.
  void dispatch_queue(storage::Store& db);

  HttpResponse dispatch(const HttpRequest& req);
};

// app_studies.cpp, shared with app.cpp (live sessions)
std::int64_t session_deadline(storage::Store& db, const storage::ParticipantSession& s,
                              const storage::Study& study);
Result<storage::ParticipantSession> finish_session(App::Impl& app, storage::Store& db,
                                                   const storage::ParticipantSession& s,
                                                   std::int64_t now, storage::SessionStatus how,
                                                   std::optional<std::string> code = std::nullopt);

void register_account_routes(App::Impl& app);
void register_study_routes(App::Impl& app);
void register_research_routes(App::Impl& app);  // app_research.cpp
void register_object_routes(App::Impl& app);    // app_objects.cpp

// JSON views of records (no secrets: never password hashes or token hashes).
json user_json(const storage::User& u);
json study_json(const storage::Study& s);
json condition_json(const storage::Condition& c);
json environment_json(const storage::Environment& e);
json slot_json(const storage::Slot& s);
json session_json(const storage::ParticipantSession& s);
json participant_json(const storage::StudyParticipant& p);
// The study's completion redirect for this participant and code (app_studies.cpp).
std::optional<std::string> completion_redirect_for(storage::Store& db, const storage::Study& study,
                                                   std::int64_t user_id, const std::string& code);
inline json opt_json(const std::optional<std::string>& v) {
  return v ? json(*v) : json(nullptr);
}

// Whether the request's Content-Type is one of the archive types an upload
// route takes (.zip, .tar.gz, octet-stream; app_objects.cpp).
bool is_archive_content_type(const HttpRequest& req);

// Content-Type of a body-carrying request must be application/json.
Status require_json_content(const HttpRequest& req);

}  // namespace grasplab::server
