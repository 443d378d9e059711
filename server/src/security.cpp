#include "grasplab/server/security.hpp"

#include <sodium.h>

#include <mutex>
#include <vector>

namespace grasplab::server {

Status init_security() {
  static std::once_flag once;
  static int rc = 0;
  std::call_once(once, [] { rc = sodium_init(); });
  if (rc < 0) return make_error("internal", "libsodium failed to initialise");
  return ok_status();
}

Result<KdfStrength> parse_kdf_strength(std::string_view s) {
  if (s == "min") return KdfStrength::min;
  if (s == "interactive") return KdfStrength::interactive;
  if (s == "moderate") return KdfStrength::moderate;
  return make_error("invalid_argument", "kdf must be one of min, interactive, moderate", "kdf");
}

std::string_view to_string(KdfStrength k) {
  switch (k) {
    case KdfStrength::min:
      return "min";
    case KdfStrength::interactive:
      return "interactive";
    case KdfStrength::moderate:
      return "moderate";
  }
  return "interactive";
}

PasswordHasher::PasswordHasher(KdfStrength strength) {
  (void)init_security();
  switch (strength) {
    case KdfStrength::min:
      ops_ = crypto_pwhash_argon2id_OPSLIMIT_MIN;
      mem_ = crypto_pwhash_argon2id_MEMLIMIT_MIN;
      break;
    case KdfStrength::moderate:
      ops_ = crypto_pwhash_argon2id_OPSLIMIT_MODERATE;
      mem_ = crypto_pwhash_argon2id_MEMLIMIT_MODERATE;
      break;
    case KdfStrength::interactive:
    default:
      ops_ = crypto_pwhash_argon2id_OPSLIMIT_INTERACTIVE;
      mem_ = crypto_pwhash_argon2id_MEMLIMIT_INTERACTIVE;
      break;
  }
  auto h = hash(random_token(16));
  if (h.ok()) dummy_hash_ = std::move(h.value());
}

Result<std::string> PasswordHasher::hash(std::string_view password) const {
  char out[crypto_pwhash_argon2id_STRBYTES];
  if (crypto_pwhash_argon2id_str(out, password.data(), password.size(), ops_, mem_) != 0)
    return make_error("internal", "out of memory while hashing the password");
  return std::string(out);
}

bool PasswordHasher::verify(std::string_view encoded, std::string_view password) const {
  if (encoded.empty() || encoded.size() >= crypto_pwhash_argon2id_STRBYTES) return false;
  if (encoded.rfind("$argon2id$", 0) != 0) return false;
  std::string z(encoded);  // NUL-terminated copy
  return crypto_pwhash_argon2id_str_verify(z.c_str(), password.data(), password.size()) == 0;
}

bool PasswordHasher::needs_rehash(std::string_view encoded) const {
  std::string z(encoded);
  return crypto_pwhash_argon2id_str_needs_rehash(z.c_str(), ops_, mem_) != 0;
}

void PasswordHasher::dummy_verify(std::string_view password) const {
  if (!dummy_hash_.empty()) (void)verify(dummy_hash_, password);
}

namespace {
std::string base64url(const unsigned char* data, std::size_t n) {
  std::vector<char> out(sodium_base64_encoded_len(n, sodium_base64_VARIANT_URLSAFE_NO_PADDING));
  sodium_bin2base64(out.data(), out.size(), data, n, sodium_base64_VARIANT_URLSAFE_NO_PADDING);
  return std::string(out.data());
}
}  // namespace

std::string random_token(std::size_t bytes) {
  (void)init_security();
  std::vector<unsigned char> buf(bytes);
  randombytes_buf(buf.data(), buf.size());
  std::string s = base64url(buf.data(), buf.size());
  sodium_memzero(buf.data(), buf.size());
  return s;
}

std::string random_code(std::size_t length) {
  (void)init_security();
  static constexpr char kAlphabet[] = "ABCDEFGHJKLMNPQRSTUVWXYZ23456789";  // 32 symbols
  std::string s;
  s.reserve(length);
  for (std::size_t i = 0; i < length; ++i) s.push_back(kAlphabet[randombytes_uniform(32)]);
  return s;
}

std::string token_digest(std::string_view token) {
  unsigned char h[crypto_hash_sha256_BYTES];
  crypto_hash_sha256(h, reinterpret_cast<const unsigned char*>(token.data()), token.size());
  char hex[crypto_hash_sha256_BYTES * 2 + 1];
  sodium_bin2hex(hex, sizeof hex, h, sizeof h);
  return std::string(hex);
}

std::string csrf_token_for(std::string_view session_token) {
  static constexpr char kKey[] = "grasplab-csrf-v1";
  unsigned char h[32];
  crypto_generichash(h, sizeof h, reinterpret_cast<const unsigned char*>(session_token.data()),
                     session_token.size(), reinterpret_cast<const unsigned char*>(kKey),
                     sizeof kKey - 1);
  return base64url(h, sizeof h);
}

bool constant_time_equals(std::string_view a, std::string_view b) {
  if (a.size() != b.size()) return false;
  if (a.empty()) return true;
  return sodium_memcmp(a.data(), b.data(), a.size()) == 0;
}

}  // namespace grasplab::server
