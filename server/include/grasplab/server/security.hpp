// Security primitives (libsodium): argon2id password hashes, random tokens
// from the CSPRNG, token digests for storage, constant-time comparison.
// Every function is thread-safe; call init_security() once before use
// (idempotent; App does it).
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>

#include "grasplab/core/result.hpp"

namespace grasplab::server {

// Initialises libsodium. Error "internal" if the library cannot start.
Status init_security();

// argon2id cost. `interactive` (2 passes, 64 MiB) is the production default;
// `moderate` (3 passes, 256 MiB) for high-value accounts; `min` (1 pass,
// 8 KiB) only for tests and benchmarks — never in production.
enum class KdfStrength { min, interactive, moderate };
Result<KdfStrength> parse_kdf_strength(std::string_view s);
std::string_view to_string(KdfStrength k);

// Passwords are 8..1024 bytes of UTF-8 (checked by the API layer).
inline constexpr std::size_t kMinPasswordBytes = 8;
inline constexpr std::size_t kMaxPasswordBytes = 1024;

class PasswordHasher {
 public:
  explicit PasswordHasher(KdfStrength strength = KdfStrength::interactive);
  // An encoded "$argon2id$v=19$m=...,t=...,p=1$salt$hash" string (random salt).
  // Error "internal" when memory for the KDF could not be allocated.
  Result<std::string> hash(std::string_view password) const;
  // True when `password` matches `encoded`. False on mismatch or a malformed
  // encoded string (never throws).
  bool verify(std::string_view encoded, std::string_view password) const;
  // True when `encoded` was made with other costs than this hasher's.
  bool needs_rehash(std::string_view encoded) const;
  // Spends about the time of one verify; used when the account does not
  // exist, so that response timing does not reveal which usernames exist.
  void dummy_verify(std::string_view password) const;

 private:
  unsigned long long ops_;
  std::size_t mem_;
  std::string dummy_hash_;
};

// `bytes` random bytes from the CSPRNG, base64url without padding
// (32 bytes -> 43 characters).
std::string random_token(std::size_t bytes = 32);
// A short human-typable code from [A-Z2-9] without lookalikes (completion codes).
std::string random_code(std::size_t length = 10);
// SHA-256 of the token, lower-case hex (64 characters). What the database stores.
std::string token_digest(std::string_view token);
// CSRF token of a login session, derived from its session token:
// base64url(BLAKE2b-256(key = "grasplab-csrf", session_token)).
std::string csrf_token_for(std::string_view session_token);
// Constant-time equality (lengths may differ: then false).
bool constant_time_equals(std::string_view a, std::string_view b);

}  // namespace grasplab::server
