// LabApi: the HTTP side of a scripted participant or researcher, over the
// server's public JSON API (docs/api.md) on a loopback address: signing in
// (login or one-time link), the CSRF token and Origin header on every
// state-changing request, the participant's way into a session (queue or
// slot) and the researcher calls a crowd run needs. Not thread-safe: one
// LabApi per thread.
#pragma once

#include <atomic>
#include <cstdint>
#include <memory>
#include <optional>
#include <string>

#include <nlohmann/json.hpp>

#include "grasplab/bots/endpoint.hpp"
#include "grasplab/core/result.hpp"

namespace grasplab::bots {

class HttpClient;

struct ApiReply {
  int status = 0;
  nlohmann::json body;  // parsed JSON body ({} when empty or not JSON)
};

// A participant's live session, as POST /api/studies/{id}/enter returns it.
struct EnteredSession {
  std::int64_t session_id = 0;
  std::int64_t condition_id = 0;
  std::int64_t environment_id = 0;
  std::string feedback;  // none|score|full (from the condition)
  double seconds_remaining = 0;
  double queue_wait_s = 0;  // time spent waiting in the queue or for the slot
};

class LabApi {
 public:
  explicit LabApi(Endpoint endpoint, int timeout_ms = 30'000);
  ~LabApi();
  LabApi(LabApi&&) noexcept;
  LabApi& operator=(LabApi&&) noexcept;

  // One request; the JSON body is sent for POST/PATCH/PUT. Adds Origin and
  // X-CSRF-Token. Errors: io_error (transport); an HTTP status outside
  // 200..299 becomes an Error whose code is the API's error code
  // (conflict, forbidden, ...), message "METHOD PATH -> STATUS: message",
  // field as the API named it.
  Result<ApiReply> call(const std::string& method, const std::string& path,
                        const nlohmann::json& body = nlohmann::json::object());

  // POST /api/auth/login. Errors as call (invalid_credentials, rate_limited).
  Status login(const std::string& username, const std::string& password);
  // POST /api/participant/enter with a one-time link token; returns the
  // link's study id.
  Result<std::int64_t> enter_link(const std::string& token);

  // Gets the participant into a live session of the study: queue or slot
  // wait as the server says (GET /api/me/session), polling at most every
  // `poll_s` and giving up after `max_wait_s` (error timeout) or when
  // `stop` becomes true (error stopped). Then POST /api/studies/{id}/enter.
  Result<EnteredSession> join_study(std::int64_t study_id, double max_wait_s, double poll_s = 0.5,
                                    const std::atomic<bool>* stop = nullptr);

  // The session cookie's token (for Authorization: Bearer) and the
  // Cookie header value for the WebSocket upgrade.
  std::string session_token() const;
  std::string cookie_header() const;
  const Endpoint& endpoint() const { return endpoint_; }
  const std::string& csrf() const { return csrf_; }

 private:
  Endpoint endpoint_;
  std::unique_ptr<HttpClient> http_;
  std::string csrf_;
};

}  // namespace grasplab::bots
