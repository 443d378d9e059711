// Result<T>: a value or an Error. Expected failures (bad input, missing file,
// unreachable pose, locked database) travel as values up to the boundary,
// where they become an HTTP status or a protocol error reply.
#pragma once

#include <cassert>
#include <string>
#include <utility>
#include <variant>

namespace grasplab {

// What went wrong, in words a user can act on.
//   code:    a stable machine-readable token, e.g. "invalid_argument",
//            "not_found", "out_of_range", "io_error", "corrupt", "busy".
//   message: one sentence naming what was wrong.
//   field:   the input field at fault ("pose.position.x"), empty if none.
struct Error {
  std::string code;
  std::string message;
  std::string field;

  std::string to_string() const {
    std::string s = code + ": " + message;
    if (!field.empty()) s += " (field " + field + ")";
    return s;
  }
};

inline Error make_error(std::string code, std::string message, std::string field = {}) {
  return Error{std::move(code), std::move(message), std::move(field)};
}

template <class T>
class [[nodiscard]] Result {
 public:
  Result(T value) : v_(std::move(value)) {}        // NOLINT: implicit by design
  Result(Error error) : v_(std::move(error)) {}    // NOLINT: implicit by design

  bool ok() const { return v_.index() == 0; }
  explicit operator bool() const { return ok(); }

  T& value() & { assert(ok()); return std::get<0>(v_); }
  const T& value() const& { assert(ok()); return std::get<0>(v_); }
  T&& value() && { assert(ok()); return std::get<0>(std::move(v_)); }
  T* operator->() { return &value(); }
  const T* operator->() const { return &value(); }
  T& operator*() & { return value(); }
  const T& operator*() const& { return value(); }

  const Error& error() const { assert(!ok()); return std::get<1>(v_); }

 private:
  std::variant<T, Error> v_;
};

// Result<void>: success or an Error.
struct Ok {};
using Status = Result<Ok>;
inline Status ok_status() { return Ok{}; }

}  // namespace grasplab
