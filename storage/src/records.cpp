#include "grasplab/storage/records.hpp"

#include <array>
#include <cmath>
#include <cstring>

namespace grasplab::storage {
namespace {

template <class E, std::size_t N>
Result<E> parse_token(std::string_view s, std::string_view field,
                      const std::array<std::string_view, N>& names) {
  for (std::size_t i = 0; i < N; ++i)
    if (names[i] == s) return static_cast<E>(i);
  std::string allowed;
  for (std::size_t i = 0; i < N; ++i) {
    if (i) allowed += ", ";
    allowed += names[i];
  }
  std::string shown(s.substr(0, 40));
  return make_error("invalid_argument", "'" + shown + "' is not one of: " + allowed,
                    std::string(field));
}

constexpr std::array<std::string_view, 3> kRoles = {"participant", "researcher", "admin"};
constexpr std::array<std::string_view, 3> kFeedback = {"none", "score", "full"};
constexpr std::array<std::string_view, 3> kStudyStatus = {"draft", "active", "closed"};
constexpr std::array<std::string_view, 3> kSessionStatus = {"active", "completed", "aborted"};
constexpr std::array<std::string_view, 3> kQueueStatus = {"waiting", "assigned", "left"};
constexpr std::array<std::string_view, 2> kArms = {"left", "right"};
constexpr std::array<std::string_view, 3> kMergeLabels = {"unknown", "yes", "no"};
constexpr std::array<std::string_view, 2> kLabelSources = {"researcher", "simulation"};
constexpr std::array<std::string_view, 2> kCloudKinds = {"demonstration", "model"};
constexpr std::array<std::string_view, 5> kRunStatus = {"queued", "running", "succeeded", "failed",
                                                        "cancelled"};

constexpr std::array<std::string_view, 4> kPlatforms = {"none", "prolific", "mturk", "generic"};
constexpr std::array<std::string_view, 3> kRepeatRules = {"resume", "refuse", "allow"};
constexpr std::array<std::string_view, 3> kConsent = {"pending", "accepted", "declined"};

constexpr std::size_t kPressureHeader = 12;

}  // namespace

std::string_view to_string(Role v) {
  return kRoles[static_cast<std::size_t>(v)];
}
std::string_view to_string(FeedbackLevel v) {
  return kFeedback[static_cast<std::size_t>(v)];
}
std::string_view to_string(StudyStatus v) {
  return kStudyStatus[static_cast<std::size_t>(v)];
}
std::string_view to_string(SessionStatus v) {
  return kSessionStatus[static_cast<std::size_t>(v)];
}
std::string_view to_string(QueueStatus v) {
  return kQueueStatus[static_cast<std::size_t>(v)];
}
std::string_view to_string(Arm v) {
  return kArms[static_cast<std::size_t>(v)];
}
std::string_view to_string(MergeLabel v) {
  return kMergeLabels[static_cast<std::size_t>(v)];
}
std::string_view to_string(LabelSource v) {
  return kLabelSources[static_cast<std::size_t>(v)];
}
std::string_view to_string(CloudKind v) {
  return kCloudKinds[static_cast<std::size_t>(v)];
}
std::string_view to_string(RunStatus v) {
  return kRunStatus[static_cast<std::size_t>(v)];
}

Result<Role> parse_role(std::string_view s, std::string_view f) {
  return parse_token<Role>(s, f, kRoles);
}
Result<FeedbackLevel> parse_feedback_level(std::string_view s, std::string_view f) {
  return parse_token<FeedbackLevel>(s, f, kFeedback);
}
Result<StudyStatus> parse_study_status(std::string_view s, std::string_view f) {
  return parse_token<StudyStatus>(s, f, kStudyStatus);
}
Result<SessionStatus> parse_session_status(std::string_view s, std::string_view f) {
  return parse_token<SessionStatus>(s, f, kSessionStatus);
}
Result<QueueStatus> parse_queue_status(std::string_view s, std::string_view f) {
  return parse_token<QueueStatus>(s, f, kQueueStatus);
}
Result<Arm> parse_arm(std::string_view s, std::string_view f) {
  return parse_token<Arm>(s, f, kArms);
}
Result<MergeLabel> parse_merge_label(std::string_view s, std::string_view f) {
  return parse_token<MergeLabel>(s, f, kMergeLabels);
}
Result<LabelSource> parse_label_source(std::string_view s, std::string_view f) {
  return parse_token<LabelSource>(s, f, kLabelSources);
}
Result<CloudKind> parse_cloud_kind(std::string_view s, std::string_view f) {
  return parse_token<CloudKind>(s, f, kCloudKinds);
}
Result<RunStatus> parse_run_status(std::string_view s, std::string_view f) {
  return parse_token<RunStatus>(s, f, kRunStatus);
}
std::string_view to_string(CrowdPlatform v) {
  return kPlatforms[static_cast<std::size_t>(v)];
}
std::string_view to_string(RepeatRule v) {
  return kRepeatRules[static_cast<std::size_t>(v)];
}
std::string_view to_string(ConsentState v) {
  return kConsent[static_cast<std::size_t>(v)];
}
Result<CrowdPlatform> parse_crowd_platform(std::string_view s, std::string_view f) {
  return parse_token<CrowdPlatform>(s, f, kPlatforms);
}
Result<RepeatRule> parse_repeat_rule(std::string_view s, std::string_view f) {
  return parse_token<RepeatRule>(s, f, kRepeatRules);
}
Result<ConsentState> parse_consent_state(std::string_view s, std::string_view f) {
  return parse_token<ConsentState>(s, f, kConsent);
}

Status check_platform_id(std::string_view field, std::string_view s) {
  if (s.empty() || s.size() > kMaxPlatformId)
    return make_error("invalid_argument",
                      std::string(field) + " must be 1.." + std::to_string(kMaxPlatformId) +
                          " characters (got " + std::to_string(s.size()) + ")",
                      std::string(field));
  for (char c : s) {
    const bool ok = (c >= 'A' && c <= 'Z') || (c >= 'a' && c <= 'z') || (c >= '0' && c <= '9') ||
                    c == '.' || c == '_' || c == '~' || c == ':' || c == '@' || c == '-';
    if (!ok)
      return make_error(
          "invalid_argument",
          std::string(field) + " may hold only letters, digits and . _ ~ : @ - (a platform id)",
          std::string(field));
  }
  return ok_status();
}

Status check_redirect_url(std::string_view field, std::string_view s) {
  if (s.empty()) return ok_status();
  if (s.size() > kMaxRedirectUrl)
    return make_error("invalid_argument",
                      std::string(field) + " is longer than " + std::to_string(kMaxRedirectUrl),
                      std::string(field));
  if (!(s.starts_with("https://") || s.starts_with("http://")) || s.size() < 10)
    return make_error("invalid_argument",
                      std::string(field) + " must be an http:// or https:// URL",
                      std::string(field));
  for (char c : s) {
    const auto u = static_cast<unsigned char>(c);
    if (u <= 0x20 || u >= 0x7f || c == '"' || c == '\'' || c == '<' || c == '>' || c == '\\')
      return make_error("invalid_argument",
                        std::string(field) +
                            " may not hold spaces, quotes, angle brackets or non-ASCII characters",
                        std::string(field));
  }
  return ok_status();
}

std::vector<std::uint8_t> encode_pressure_blob(const PressureArray& a) {
  const std::size_t n =
      std::min<std::size_t>(a.values.size(), static_cast<std::size_t>(a.rows) * a.cols);
  std::vector<std::uint8_t> out(kPressureHeader + static_cast<std::size_t>(a.rows) * a.cols * 4, 0);
  std::memcpy(out.data(), "GLFP", 4);
  auto put16 = [&](std::size_t off, std::uint16_t v) {
    out[off] = static_cast<std::uint8_t>(v & 0xff);
    out[off + 1] = static_cast<std::uint8_t>(v >> 8);
  };
  put16(4, 1);
  put16(6, a.rows);
  put16(8, a.cols);
  put16(10, 0);
  for (std::size_t i = 0; i < n; ++i) {
    std::uint32_t bits;
    std::memcpy(&bits, &a.values[i], 4);
    for (int k = 0; k < 4; ++k)
      out[kPressureHeader + i * 4 + k] = static_cast<std::uint8_t>((bits >> (8 * k)) & 0xff);
  }
  return out;
}

Result<PressureArray> decode_pressure_blob(std::span<const std::uint8_t> blob) {
  if (blob.size() < kPressureHeader)
    return make_error("corrupt", "pressure blob shorter than its 12-byte header");
  if (std::memcmp(blob.data(), "GLFP", 4) != 0)
    return make_error("corrupt", "pressure blob does not start with magic GLFP");
  auto get16 = [&](std::size_t off) {
    return static_cast<std::uint16_t>(blob[off] | (blob[off + 1] << 8));
  };
  if (get16(4) != 1)
    return make_error("corrupt", "pressure blob version " + std::to_string(get16(4)) +
                                     " is not supported (expected 1)");
  PressureArray a;
  a.rows = get16(6);
  a.cols = get16(8);
  if (a.rows > kMaxPressureDim || a.cols > kMaxPressureDim)
    return make_error("corrupt", "pressure array larger than 64 x 64 cells");
  const std::size_t n = static_cast<std::size_t>(a.rows) * a.cols;
  if (blob.size() != kPressureHeader + n * 4)
    return make_error("corrupt", "pressure blob is " + std::to_string(blob.size()) +
                                     " bytes, header says " +
                                     std::to_string(kPressureHeader + n * 4));
  a.values.resize(n);
  for (std::size_t i = 0; i < n; ++i) {
    const std::uint8_t* p = blob.data() + kPressureHeader + i * 4;
    const std::uint32_t bits =
        static_cast<std::uint32_t>(p[0]) | (static_cast<std::uint32_t>(p[1]) << 8) |
        (static_cast<std::uint32_t>(p[2]) << 16) | (static_cast<std::uint32_t>(p[3]) << 24);
    std::memcpy(&a.values[i], &bits, 4);
    if (!std::isfinite(a.values[i]))
      return make_error("corrupt", "pressure cell " + std::to_string(i) + " is not finite");
  }
  return a;
}

}  // namespace grasplab::storage
