// Record types of the grasplab database (SPEC sections 3 and 4). Plain value
// types, no database handles: every backend (SQLite today, PostgreSQL later)
// reads and writes exactly these.
//
// Conventions for every record:
//   - ids are positive 64-bit integers assigned by the store; 0 = "none yet".
//   - times are milliseconds since the Unix epoch, UTC (`*_ms`).
//   - std::optional fields map to SQL NULL.
//   - poses carry their frame; demonstration gripper poses are in base_link,
//     model grasp poses in the model's own frame ("model").
//   - "*_json" fields hold one JSON document (validated on write).
//   - Limits below are checked on every write; a violation is an Error with
//     code "invalid_argument", the offending field and the allowed range.
#pragma once

#include <cstddef>
#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "grasplab/core/geometry.hpp"
#include "grasplab/core/point_cloud.hpp"
#include "grasplab/core/result.hpp"

namespace grasplab::storage {

// ---- limits (bytes unless stated) -----------------------------------------
inline constexpr std::size_t kMaxEmail = 254;
inline constexpr std::size_t kMinUsername = 3;
inline constexpr std::size_t kMaxUsername = 64;
inline constexpr std::size_t kMaxPasswordHash = 512;  // argon2id encoded string
inline constexpr std::size_t kMaxTokenHash = 128;     // hex/base64 of a digest
inline constexpr std::size_t kMaxSecret = 256;        // CSRF secret text
inline constexpr std::size_t kMaxName = 200;          // study/condition/env names
inline constexpr std::size_t kMaxDescription = 20'000;
inline constexpr std::size_t kMaxLayout = 4'096;  // interface layout (name or JSON)
inline constexpr std::size_t kMaxLabel = 100;     // object labels
inline constexpr std::size_t kMaxCompletionCode = 64;
inline constexpr std::size_t kMaxPlatformId = 128;    // a crowd platform's id ([A-Za-z0-9._~:@-])
inline constexpr std::size_t kMaxRedirectUrl = 2048;  // completion redirect URL template
inline constexpr std::size_t kMinOpenToken = 16;      // study open link token ([A-Za-z0-9_-])
inline constexpr std::size_t kMaxOpenToken = 64;
inline constexpr std::size_t kMaxEventType = 64;
inline constexpr std::size_t kMaxEventPayload = 64 * 1024;
inline constexpr std::size_t kMaxJson = 1024 * 1024;            // metadata, params, metrics
inline constexpr std::size_t kMaxStreamLimitsJson = 1024;       // a study's stream limits
inline constexpr std::size_t kMaxSceneState = 4 * 1024 * 1024;  // environment scene JSON
inline constexpr std::size_t kMaxImageBytes = 8 * 1024 * 1024;  // head image JPEG
inline constexpr std::size_t kMaxReportText = 4 * 1024 * 1024;
inline constexpr std::size_t kMaxReportBlob = 64 * 1024 * 1024;
inline constexpr std::size_t kMaxFrameName = 64;
inline constexpr std::size_t kMaxPressureDim = 64;  // rows, cols of a finger array
inline constexpr std::int64_t kMinSessionLengthS = 60;
inline constexpr std::int64_t kMaxSessionLengthS = 24 * 3600;
inline constexpr std::int64_t kDefaultSessionLengthS = 1200;  // 20 minutes (paper)
inline constexpr std::int64_t kMaxSlotCapacity = 100;
inline constexpr std::int64_t kMaxSlotLengthMs = 24LL * 3600 * 1000;
inline constexpr std::int64_t kMaxListLimit = 10'000;  // rows per list call

// ---- enumerations ------------------------------------------------------------
// Each enum has to_string (the token stored in the database and used in JSON)
// and parse_* (returns invalid_argument naming `field` on an unknown token).

enum class Role { participant, researcher, admin };
enum class FeedbackLevel { none, score, full };  // paper §4.2 conditions
enum class StudyStatus { draft, active, closed };
enum class SessionStatus { active, completed, aborted };
enum class QueueStatus { waiting, assigned, left };
enum class Arm { left, right };
enum class MergeLabel { unknown, yes, no };
enum class LabelSource { researcher, simulation };
enum class CloudKind { demonstration, model };
enum class RunStatus { queued, running, succeeded, failed, cancelled };
// The crowd platform participants of a study come from (which URL
// parameters the participant links read; docs/api.md "Crowd platforms").
enum class CrowdPlatform { none, prolific, mturk, generic };
// What a returning platform participant id gets: its own session (or end
// page) back, a refusal, or a new session of its own.
enum class RepeatRule { resume, refuse, allow };
enum class ConsentState { pending, accepted, declined };

std::string_view to_string(Role v);
std::string_view to_string(FeedbackLevel v);
std::string_view to_string(StudyStatus v);
std::string_view to_string(SessionStatus v);
std::string_view to_string(QueueStatus v);
std::string_view to_string(Arm v);
std::string_view to_string(MergeLabel v);
std::string_view to_string(LabelSource v);
std::string_view to_string(CloudKind v);
std::string_view to_string(RunStatus v);
std::string_view to_string(CrowdPlatform v);
std::string_view to_string(RepeatRule v);
std::string_view to_string(ConsentState v);

Result<Role> parse_role(std::string_view s, std::string_view field = "role");
Result<FeedbackLevel> parse_feedback_level(std::string_view s,
                                           std::string_view field = "feedback_level");
Result<StudyStatus> parse_study_status(std::string_view s, std::string_view field = "status");
Result<SessionStatus> parse_session_status(std::string_view s, std::string_view field = "status");
Result<QueueStatus> parse_queue_status(std::string_view s, std::string_view field = "status");
Result<Arm> parse_arm(std::string_view s, std::string_view field = "arm");
Result<MergeLabel> parse_merge_label(std::string_view s, std::string_view field = "label");
Result<LabelSource> parse_label_source(std::string_view s, std::string_view field = "source");
Result<CloudKind> parse_cloud_kind(std::string_view s, std::string_view field = "kind");
Result<RunStatus> parse_run_status(std::string_view s, std::string_view field = "status");
Result<CrowdPlatform> parse_crowd_platform(std::string_view s, std::string_view field = "platform");
Result<RepeatRule> parse_repeat_rule(std::string_view s, std::string_view field = "repeat_rule");
Result<ConsentState> parse_consent_state(std::string_view s, std::string_view field = "consent");

// A crowd platform id (participant, study or session id of the platform):
// 1..kMaxPlatformId characters of [A-Za-z0-9._~:@-]; invalid_argument
// naming `field` otherwise.
Status check_platform_id(std::string_view field, std::string_view s);
// A completion redirect URL template: empty (none) or http(s)://..., at most
// kMaxRedirectUrl, printable ASCII without spaces, quotes or angle brackets.
Status check_redirect_url(std::string_view field, std::string_view s);

// ---- accounts ------------------------------------------------------------------

struct NewUser {
  std::optional<std::string> email{};  // <= kMaxEmail, must contain '@'; unique
  std::string username{};              // kMinUsername..kMaxUsername, printable; unique
  Role role = Role::participant;
  std::optional<std::string> password_hash{};  // argon2id string from the server; null = no login
  bool anonymous = false;                      // created from a one-time participant link
  std::int64_t created_at_ms = 0;
};

struct User {
  std::int64_t id = 0;
  std::optional<std::string> email{};
  std::string username{};
  Role role = Role::participant;
  std::optional<std::string> password_hash{};
  bool anonymous = false;
  bool disabled = false;
  std::int64_t created_at_ms = 0;
};

// A login session. Only the hash of the cookie token is stored.
struct AuthSession {
  std::string token_hash{};  // 1..kMaxTokenHash; unique
  std::int64_t user_id = 0;
  std::int64_t created_at_ms = 0;
  std::int64_t expires_at_ms = 0;  // > created_at_ms
  std::string csrf_secret{};       // 1..kMaxSecret
};

struct PasswordResetToken {
  std::string token_hash{};  // 1..kMaxTokenHash; unique
  std::int64_t user_id = 0;
  std::int64_t created_at_ms = 0;
  std::int64_t expires_at_ms = 0;
  std::optional<std::int64_t> used_at_ms{};
};

// ---- studies -------------------------------------------------------------------

struct NewStudy {
  std::string name{};                      // 1..kMaxName
  std::string description{};               // 0..kMaxDescription
  std::optional<std::int64_t> start_ms{};  // first day participants may take part
  std::optional<std::int64_t> end_ms{};    // last moment (>= start_ms when both set)
  std::int64_t session_length_s = kDefaultSessionLengthS;  // kMinSessionLengthS..kMaxSessionLengthS
  bool repeatable = false;         // a participant may take part more than once
  bool anonymous_allowed = false;  // one-time links create anonymous participants
  StudyStatus status = StudyStatus::draft;
  // crowd platform settings (docs/api.md "Crowd platforms")
  CrowdPlatform platform = CrowdPlatform::none;
  std::string completion_redirect{};  // 0..kMaxRedirectUrl; "" = none; {code} etc. filled in
  RepeatRule repeat_rule = RepeatRule::resume;
  std::string consent_text{};               // 0..kMaxDescription; "" = no consent step
  std::optional<std::string> open_token{};  // study open link /s/<token>; unique; null = none
  // the participants' camera stream limits, a JSON object (the server
  // checks its members, docs/api.md "Stream limits"); "{}" = the server's
  std::string stream_limits_json = "{}";     // <= kMaxStreamLimitsJson
  std::optional<std::int64_t> created_by{};  // user id
  std::int64_t created_at_ms = 0;
};

struct Study {
  std::int64_t id = 0;
  std::string name{};
  std::string description{};
  std::optional<std::int64_t> start_ms{};
  std::optional<std::int64_t> end_ms{};
  std::int64_t session_length_s = kDefaultSessionLengthS;
  bool repeatable = false;
  bool anonymous_allowed = false;
  StudyStatus status = StudyStatus::draft;
  // crowd platform settings (docs/api.md "Crowd platforms")
  CrowdPlatform platform = CrowdPlatform::none;
  std::string completion_redirect{};  // 0..kMaxRedirectUrl; "" = none; {code} etc. filled in
  RepeatRule repeat_rule = RepeatRule::resume;
  std::string consent_text{};               // 0..kMaxDescription; "" = no consent step
  std::optional<std::string> open_token{};  // study open link /s/<token>; unique; null = none
  std::string stream_limits_json = "{}";    // JSON object; "{}" = the server's limits
  std::optional<std::int64_t> created_by{};
  std::int64_t created_at_ms = 0;
};

// A participant's record in one study: the crowd platform ids they came
// with and their consent decision. One per (study, user); a platform
// participant id has one record per attempt (attempt 1, and 2, 3... only
// under RepeatRule::allow), unique per (study, platform_pid, attempt).
struct StudyParticipant {
  std::int64_t study_id = 0;
  std::int64_t user_id = 0;
  CrowdPlatform platform = CrowdPlatform::none;
  std::optional<std::string> platform_pid{};         // PROLIFIC_PID / workerId / pid
  std::optional<std::string> platform_study_id{};    // STUDY_ID / hitId
  std::optional<std::string> platform_session_id{};  // SESSION_ID / assignmentId
  std::int64_t attempt = 1;  // 1..; add_participant: 0 = next free attempt of platform_pid
  ConsentState consent = ConsentState::pending;
  std::optional<std::int64_t> consent_at_ms{};
  std::int64_t created_at_ms = 0;
};

struct NewCondition {
  std::int64_t study_id = 0;
  std::string name{};  // 1..kMaxName, unique within the study
  FeedbackLevel feedback = FeedbackLevel::none;
  std::string interface_layout = "default";  // 1..kMaxLayout
};

struct Condition {
  std::int64_t id = 0;
  std::int64_t study_id = 0;
  std::string name{};
  FeedbackLevel feedback = FeedbackLevel::none;
  std::string interface_layout{};
};

// The condition a participant was given in a study (one per user and study).
struct ConditionAssignment {
  std::int64_t study_id = 0;
  std::int64_t user_id = 0;
  std::int64_t condition_id = 0;
  std::int64_t assigned_at_ms = 0;
  bool newly_assigned = false;  // false when the user already had one (idempotent)
};

// ---- environments (simulated lab scenes) ---------------------------------------

struct NewEnvironment {
  std::string name{};                  // 1..kMaxName, unique
  std::string object_set = "default";  // 1..kMaxName
  std::int64_t seed = 0;
  std::int64_t created_at_ms = 0;
};

struct Environment {
  std::int64_t id = 0;
  std::string name{};
  std::string object_set{};
  std::int64_t seed = 0;
  std::optional<std::string> scene_state_json{};  // persisted object poses; <= kMaxSceneState
  std::int64_t scene_version = 0;                 // 0 = never saved; +1 per save
  std::int64_t created_at_ms = 0;
  std::int64_t updated_at_ms = 0;
};

// ---- lab nodes -------------------------------------------------------------------

// An environment's lease to one lab node (docs/deploy.md "Several nodes"):
// the environment is live on that node while the lease is unexpired.
inline constexpr std::size_t kMaxNodeName = 64;   // [a-z0-9-], starts with a letter or digit
inline constexpr std::size_t kMaxNodeUrl = 512;   // where the node is reached
inline constexpr std::size_t kMaxInstance = 64;   // a node process's random id
inline constexpr std::int64_t kMinLeaseTtlMs = 1000;
inline constexpr std::int64_t kMaxLeaseTtlMs = 600'000;
struct EnvironmentLease {
  std::int64_t environment_id = 0;
  std::string node{};      // the node's name (--node)
  std::string node_url{};  // the node's own address (--advertise)
  std::string instance{};  // the holding process (a restarted node is a new instance)
  std::int64_t epoch = 0;  // 1, 2, ...: +1 whenever another instance takes the lease over
  std::int64_t acquired_at_ms = 0;
  std::int64_t expires_at_ms = 0;  // the holder's clock; free to take from then on
};

// ---- scheduling ------------------------------------------------------------------

struct NewSlot {
  std::int64_t study_id = 0;
  std::optional<std::int64_t> environment_id{};  // null = any free environment
  std::int64_t start_ms = 0;
  std::int64_t end_ms = 0;    // start_ms < end_ms <= start_ms + kMaxSlotLengthMs
  std::int64_t capacity = 1;  // 1..kMaxSlotCapacity
};

struct Slot {
  std::int64_t id = 0;
  std::int64_t study_id = 0;
  std::optional<std::int64_t> environment_id{};
  std::int64_t start_ms = 0;
  std::int64_t end_ms = 0;
  std::int64_t capacity = 1;
  std::int64_t booked = 0;  // number of appointments (read-only)
};

struct Appointment {
  std::int64_t id = 0;
  std::int64_t slot_id = 0;
  std::int64_t user_id = 0;
  std::int64_t booked_at_ms = 0;
};

// A one-time participant link. Only the token's hash is stored.
struct ParticipantLink {
  std::int64_t id = 0;
  std::int64_t study_id = 0;
  std::string token_hash{};  // 1..kMaxTokenHash, unique
  std::int64_t created_at_ms = 0;
  std::optional<std::int64_t> expires_at_ms{};
  std::optional<std::int64_t> used_at_ms{};
  std::optional<std::int64_t> user_id{};  // who claimed it
  std::optional<std::string> completion_code{};
};

struct QueueEntry {
  std::int64_t id = 0;
  std::int64_t study_id = 0;
  std::int64_t user_id = 0;
  std::int64_t joined_at_ms = 0;
  QueueStatus status = QueueStatus::waiting;
  std::optional<std::int64_t> environment_id{};  // set when assigned
  std::optional<std::int64_t> assigned_at_ms{};
  std::optional<std::int64_t> left_at_ms{};
};

// ---- participant sessions and events ---------------------------------------------

// Per-session counts of the paper's Fig. 9 measures.
struct SessionMeasures {
  std::int64_t successful_pickups = 0;
  std::int64_t failed_pickups = 0;
  std::int64_t successful_placements = 0;  // placed inside the highlighted section
  std::int64_t failed_placements = 0;      // placed elsewhere / dropped
};

struct NewParticipantSession {
  std::int64_t user_id = 0;
  std::int64_t study_id = 0;
  std::int64_t condition_id = 0;  // must belong to study_id
  std::int64_t environment_id = 0;
  std::optional<std::int64_t> slot_id{};
  std::optional<std::int64_t> link_id{};  // the participant link used, if any
  std::int64_t started_at_ms = 0;
};

struct ParticipantSession {
  std::int64_t id = 0;
  std::int64_t user_id = 0;
  std::int64_t study_id = 0;
  std::int64_t condition_id = 0;
  std::int64_t environment_id = 0;
  std::optional<std::int64_t> slot_id{};
  std::optional<std::int64_t> link_id{};
  std::int64_t started_at_ms = 0;
  std::optional<std::int64_t> ended_at_ms{};
  SessionStatus status = SessionStatus::active;
  std::int64_t score = 0;
  std::optional<std::string> completion_code{};
  SessionMeasures measures{};
};

struct NewEvent {
  std::optional<std::int64_t> session_id{};  // null = environment/system event
  std::int64_t time_ms = 0;
  std::string type{};               // 1..kMaxEventType, [a-z0-9_.-]
  std::string payload_json = "{}";  // JSON, <= kMaxEventPayload
};

struct Event {
  std::int64_t id = 0;  // strictly increasing in append order
  std::optional<std::int64_t> session_id{};
  std::int64_t time_ms = 0;
  std::string type{};
  std::string payload_json{};
};

// ---- demonstrations --------------------------------------------------------------

// One fingertip pressure array: rows x cols cells, row-major, force per cell
// in newtons as produced by sim/ (finite values). rows, cols in 0..kMaxPressureDim;
// values.size() == rows * cols.
struct PressureArray {
  std::uint16_t rows = 0;
  std::uint16_t cols = 0;
  std::vector<float> values{};
};

// Finger pressure blob "GLFP" version 1 (little-endian):
//   offset 0 char[4] magic "GLFP"
//   offset 4 uint16  version = 1
//   offset 6 uint16  rows (<= 64)
//   offset 8 uint16  cols (<= 64)
//   offset 10 uint16 reserved = 0
//   offset 12 float32[rows*cols] values, row-major
// Decoding checks magic, version, dimensions, exact size and finiteness ("corrupt").
std::vector<std::uint8_t> encode_pressure_blob(const PressureArray& a);
Result<PressureArray> decode_pressure_blob(std::span<const std::uint8_t> blob);

// Simulation-only ground truth of a demonstration, kept in its own table so
// learning code cannot read it by accident.
struct GroundTruth {
  std::string object_id{};    // 1..kMaxName (the sim's object instance id)
  std::string object_name{};  // 1..kMaxName ("bowl", "rubber_duck" ...)
  Pose object_pose{};         // base_link, finite
};

// Written on every successful pickup (SPEC §3 "Demonstration record").
struct NewDemonstration {
  std::int64_t session_id = 0;  // participant, condition, environment are
                                // copied from the session when left 0
  std::int64_t user_id = 0;
  std::int64_t condition_id = 0;
  std::int64_t environment_id = 0;
  std::int64_t time_ms = 0;
  std::optional<std::string> label{};  // null until the participant names it; 1..kMaxLabel
  Arm arm = Arm::right;                // which gripper held the object
  Pose gripper_pose{};                 // base_link, finite, |q| ~ 1
  PressureArray left_finger{};
  PressureArray right_finger{};
  PointCloud cloud{};                           // segmented object before the grasp, base_link;
                                                // 1..kMaxCloudPoints finite points
  std::vector<std::uint8_t> head_image_jpeg{};  // empty or a JPEG (FF D8 FF ...), <= kMaxImageBytes
  std::optional<GroundTruth> ground_truth{};    // sim only; stored in its own table
};

// A demonstration without its blobs, for listings.
struct DemonstrationSummary {
  std::int64_t id = 0;
  std::int64_t session_id = 0;
  std::int64_t user_id = 0;
  std::int64_t study_id = 0;
  std::int64_t condition_id = 0;
  std::int64_t environment_id = 0;
  std::int64_t time_ms = 0;
  std::optional<std::string> label{};
  Arm arm = Arm::right;
  Pose gripper_pose{};
  std::int64_t point_count = 0;
  std::int64_t image_bytes = 0;
};

struct Demonstration {
  DemonstrationSummary summary{};
  PressureArray left_finger{};
  PressureArray right_finger{};
  PointCloud cloud{};
  std::vector<std::uint8_t> head_image_jpeg{};
};

struct DemonstrationFilter {
  std::optional<std::int64_t> study_id{};
  std::optional<std::int64_t> session_id{};
  std::optional<std::int64_t> condition_id{};
  std::optional<std::int64_t> user_id{};
  std::optional<std::string> label{};  // exact label
  bool only_labelled = false;
  std::int64_t after_id = 0;   // keyset paging: ids > after_id
  std::int64_t limit = 1'000;  // 1..kMaxListLimit
};

// ---- learning results --------------------------------------------------------------

struct NewObjectModel {
  std::string label{};  // 1..kMaxLabel
  PointCloud cloud{};   // frame "model" by convention; 1..kMaxCloudPoints points
  std::optional<std::int64_t> parent_run_id{};
  std::string metadata_json = "{}";  // <= kMaxJson
  std::int64_t created_at_ms = 0;
};

struct ObjectModelSummary {
  std::int64_t id = 0;
  std::string label{};
  std::optional<std::int64_t> parent_run_id{};
  std::string metadata_json{};
  std::int64_t point_count = 0;
  std::int64_t created_at_ms = 0;
  std::int64_t updated_at_ms = 0;
};

struct ObjectModel {
  ObjectModelSummary summary{};
  PointCloud cloud{};
};

struct NewModelGrasp {
  std::int64_t model_id = 0;
  Pose pose{};  // gripper pose in the model's frame, finite
  Arm arm = Arm::right;
  std::int64_t attempts = 0;   // >= 0
  std::int64_t successes = 0;  // 0..attempts
  std::optional<std::int64_t> source_demonstration_id{};
};

struct ModelGrasp {
  std::int64_t id = 0;
  std::int64_t model_id = 0;
  Pose pose{};
  Arm arm = Arm::right;
  std::int64_t attempts = 0;
  std::int64_t successes = 0;
  std::optional<std::int64_t> source_demonstration_id{};
};

// A reference to a stored cloud: a demonstration's or a model's.
struct CloudRef {
  CloudKind kind = CloudKind::demonstration;
  std::int64_t id = 0;
};

struct NewMergePair {
  CloudRef a{};
  CloudRef b{};
  std::string metrics_json = "{}";  // merge metrics (paper eq. 1-7), <= kMaxJson
  MergeLabel label = MergeLabel::unknown;
  LabelSource source = LabelSource::researcher;
  std::int64_t created_at_ms = 0;
  // The registration's rigid transform of cloud b onto cloud a (Algorithm 1's
  // target_to_base with a = base, b = target): a point p of b's cloud lies at
  // R p + t in a's cloud, R = orientation, t = position in metres; `frame`
  // names a's cloud frame (normally base_link of a's view). Empty: none was
  // recovered (rows written before schema v5, or no registration).
  std::optional<Pose> b_to_a{};
};

struct MergePair {
  std::int64_t id = 0;
  CloudRef a{};
  CloudRef b{};
  std::string metrics_json{};
  MergeLabel label = MergeLabel::unknown;
  LabelSource source = LabelSource::researcher;
  std::int64_t created_at_ms = 0;
  std::int64_t updated_at_ms = 0;
  std::optional<Pose> b_to_a{};  // as NewMergePair::b_to_a; empty on pre-v5 rows
};

struct NewLearningRun {
  std::string kind{};  // 1..kMaxEventType, [a-z0-9_.-] e.g. "build_models", "grasp_training"
  std::string parameters_json = "{}";  // <= kMaxJson
  RunStatus status = RunStatus::queued;
  std::int64_t created_at_ms = 0;
};

struct LearningRun {
  std::int64_t id = 0;
  std::string kind{};
  std::string parameters_json{};
  RunStatus status = RunStatus::queued;
  std::int64_t created_at_ms = 0;
  std::optional<std::int64_t> started_at_ms{};
  std::optional<std::int64_t> finished_at_ms{};
  std::string report_text{};                // <= kMaxReportText (Markdown/JSON)
  std::vector<std::uint8_t> report_blob{};  // <= kMaxReportBlob (e.g. a tarball of figures)
};

// ---- object library (researchers' own objects, docs/object-description.md) ----
// An object is immutable once stored: uploading the same name again makes
// the next version (1, 2, ...). Its files (the description JSON and the mesh
// and texture files it names) are kept byte for byte, so every node of a lab
// loads the same object from the database.
inline constexpr std::size_t kMaxObjectName = 64;             // [a-z0-9_.-]
inline constexpr std::size_t kMaxObjectFilePath = 255;        // relative, '/'-separated
inline constexpr std::size_t kMaxObjectFiles = 64;            // per object
inline constexpr std::size_t kMaxObjectBytes = 128ull << 20;  // all files of an object
inline constexpr std::size_t kMaxObjectPreviews = 8;
inline constexpr std::size_t kMaxPreviewBytes = 4ull << 20;  // one PNG
inline constexpr std::size_t kMaxSetMembers = 64;

struct ObjectFile {
  std::string path{};  // relative to the description, no "..", no leading '/'
  std::vector<std::uint8_t> bytes{};
};

struct NewLibraryObject {
  std::string name{};               // 1..kMaxObjectName, [a-z0-9_.-]
  std::string description_file{};   // the path (among files) of the description JSON
  std::string description_json{};   // its text (also among files), <= kMaxJson
  std::vector<ObjectFile> files{};  // 1..kMaxObjectFiles, distinct paths, <= kMaxObjectBytes total
  // Computed by the importer (object frame: origin at the bottom centre, z up).
  Vec3 extent_m{};              // bounding box size of the visual mesh, metres, each > 0
  double mass_kg = 0;           // > 0
  std::int64_t hull_count = 0;  // convex collision pieces, >= 1
  std::vector<std::vector<std::uint8_t>>
      previews{};  // PNGs (turntable views), <= kMaxObjectPreviews
  std::optional<std::int64_t> created_by{};
  std::int64_t created_at_ms = 0;
};

// An object without its file and preview bytes.
struct LibraryObject {
  std::int64_t id = 0;
  std::string name{};
  std::int64_t version = 0;  // 1 for the first upload of a name, then +1
  std::string description_file{};
  std::string description_json{};
  Vec3 extent_m{};
  double mass_kg = 0;
  std::int64_t hull_count = 0;
  std::int64_t file_count = 0;
  std::int64_t total_bytes = 0;  // of all files
  std::int64_t preview_count = 0;
  std::optional<std::int64_t> created_by{};
  std::int64_t created_at_ms = 0;
};

// A member of an object set: a built-in catalog name, or a library object
// (by id; name and version filled on read). Exactly one of the two.
struct ObjectSetMember {
  std::optional<std::string> builtin{};  // catalog name, 1..kMaxObjectName
  std::optional<std::int64_t> object_id{};
  std::string object_name{};        // read only
  std::int64_t object_version = 0;  // read only
};

struct NewObjectSet {
  std::string name{};                      // 1..kMaxName, unique (case-sensitive), no '@'
  std::vector<ObjectSetMember> members{};  // 1..kMaxSetMembers, in placement order
  // scenes of the set draw each object's resting pose (its declared
  // `resting`: upright, any stable face, or dropped free) instead of
  // standing every object upright (sim::EnvironmentConfig::varied_poses)
  bool varied_poses = false;
  std::optional<std::int64_t> created_by{};
  std::int64_t created_at_ms = 0;
};

struct ObjectSet {
  std::int64_t id = 0;
  std::string name{};
  std::vector<ObjectSetMember> members{};
  bool varied_poses = false;
  std::optional<std::int64_t> created_by{};
  std::int64_t created_at_ms = 0;
};

}  // namespace grasplab::storage
