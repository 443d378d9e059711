// The storage interface every caller uses: abstract repositories behind one
// `Store` facade. No SQL and no backend types appear here, so a PostgreSQL
// backend can be added next to the SQLite one (sqlite_store.hpp) without
// touching callers.
//
// Errors (Error::code) returned by every method:
//   invalid_argument  a field breaks its limit (Error::field names it)
//   not_found         the id / token / referenced row does not exist
//   conflict          a uniqueness or state rule (already booked, link used,
//                     name taken, stale scene version)
//   busy              the database stayed locked for the whole busy timeout
//   io_error          the disk is full or failed; nothing was written
//   corrupt           stored data failed to decode
// Every write is one transaction: it is all there after it returns ok, or
// nothing of it is there. The PostgreSQL backend (pg_store.hpp) keeps the
// same codes; "busy" there means a row or advisory lock stayed held for the
// whole lock timeout.
//
// Threading: a Store serialises its own calls (safe to share between
// threads, but calls do not run in parallel). For parallel reads open one
// Store per thread on the same file; for writes from network threads use
// DbWriter (db_writer.hpp).
#pragma once

#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "grasplab/core/result.hpp"
#include "grasplab/storage/records.hpp"

namespace grasplab::storage {

class UserRepository {
 public:
  virtual ~UserRepository() = default;
  // conflict when the username or email is taken (case-insensitive).
  virtual Result<User> create(const NewUser& u) = 0;
  virtual Result<User> get(std::int64_t id) = 0;
  virtual Result<User> find_by_username(const std::string& username) = 0;  // case-insensitive
  virtual Result<User> find_by_email(const std::string& email) = 0;        // case-insensitive
  virtual Status set_password_hash(std::int64_t id, const std::string& hash) = 0;
  virtual Status set_role(std::int64_t id, Role role) = 0;
  virtual Status set_disabled(std::int64_t id, bool disabled) = 0;
  // Ordered by id; limit 1..kMaxListLimit.
  virtual Result<std::vector<User>> list(std::int64_t after_id, std::int64_t limit) = 0;
  virtual Result<std::int64_t> count() = 0;
};

class AuthRepository {
 public:
  virtual ~AuthRepository() = default;
  virtual Status create_session(const AuthSession& s) = 0;
  // not_found when absent or expired (expires_at_ms <= now_ms).
  virtual Result<AuthSession> find_session(const std::string& token_hash, std::int64_t now_ms) = 0;
  virtual Status extend_session(const std::string& token_hash, std::int64_t expires_at_ms) = 0;
  virtual Status delete_session(const std::string& token_hash) = 0;                // ok when absent
  virtual Result<std::int64_t> delete_sessions_of_user(std::int64_t user_id) = 0;  // count
  virtual Result<std::int64_t> purge_expired(std::int64_t now_ms) = 0;  // sessions + resets removed

  virtual Status create_reset_token(const PasswordResetToken& t) = 0;
  // Atomic single use: marks the token used and returns its user id.
  // not_found when absent or expired; conflict when already used.
  virtual Result<std::int64_t> consume_reset_token(const std::string& token_hash,
                                                   std::int64_t now_ms) = 0;
  // The user id of a token consume_reset_token() would accept now, without
  // using it (a cheap check before expensive work). Same errors.
  virtual Result<std::int64_t> check_reset_token(const std::string& token_hash,
                                                 std::int64_t now_ms) = 0;
};

class StudyRepository {
 public:
  virtual ~StudyRepository() = default;
  virtual Result<Study> create_study(const NewStudy& s) = 0;
  virtual Status update_study(const Study& s) = 0;  // all fields but id, created_*
  virtual Result<Study> get_study(std::int64_t id) = 0;
  virtual Result<std::vector<Study>> list_studies() = 0;
  // The study whose open link token this is; not_found when none.
  virtual Result<Study> find_study_by_open_token(const std::string& token) = 0;

  virtual Result<Condition> create_condition(const NewCondition& c) = 0;
  virtual Status update_condition(const Condition& c) = 0;
  virtual Result<Condition> get_condition(std::int64_t id) = 0;
  virtual Result<std::vector<Condition>> list_conditions(std::int64_t study_id) = 0;

  // Balanced assignment, atomic: the study's condition with the fewest
  // assigned participants (ties: lowest condition id) is recorded for the
  // user inside one transaction. Idempotent: a user already assigned in the
  // study gets the existing assignment (newly_assigned = false).
  // not_found when the study has no conditions.
  virtual Result<ConditionAssignment> assign_condition_balanced(std::int64_t study_id,
                                                                std::int64_t user_id,
                                                                std::int64_t now_ms) = 0;
  virtual Result<ConditionAssignment> get_assignment(std::int64_t study_id,
                                                     std::int64_t user_id) = 0;
  // Number of assigned participants per condition of the study (condition id order).
  virtual Result<std::vector<std::pair<std::int64_t, std::int64_t>>> assignment_counts(
      std::int64_t study_id) = 0;

  // Participant records (crowd platform ids, consent). conflict when the
  // user already has a record in the study, or the (platform_pid, attempt)
  // is taken; attempt 0 takes the next attempt of platform_pid atomically.
  // invalid_argument on a bad platform id (check_platform_id).
  virtual Result<StudyParticipant> add_participant(const StudyParticipant& p) = 0;
  virtual Result<StudyParticipant> get_participant(std::int64_t study_id, std::int64_t user_id) = 0;
  // The latest attempt of this platform participant id; not_found when none.
  virtual Result<StudyParticipant> find_platform_participant(std::int64_t study_id,
                                                             const std::string& platform_pid) = 0;
  // Records the decision (creating a platform-less record when the user has
  // none); not_found when the study or user does not exist.
  virtual Status set_consent(std::int64_t study_id, std::int64_t user_id, ConsentState consent,
                             std::int64_t now_ms) = 0;
  // By user id.
  virtual Result<std::vector<StudyParticipant>> list_participants(std::int64_t study_id) = 0;
};

class EnvironmentRepository {
 public:
  virtual ~EnvironmentRepository() = default;
  virtual Result<Environment> create(const NewEnvironment& e) = 0;
  virtual Result<Environment> get(std::int64_t id) = 0;
  virtual Result<std::vector<Environment>> list() = 0;
  // Optimistic concurrency: succeeds only when the stored version equals
  // expected_version; returns the new version (expected_version + 1).
  // conflict on a stale version.
  virtual Result<std::int64_t> save_scene_state(std::int64_t id, const std::string& scene_json,
                                                std::int64_t expected_version,
                                                std::int64_t now_ms) = 0;
};

// Leases of environments to lab nodes. Times are the callers' clocks (ms
// since the epoch): the nodes of a lab keep NTP time, and the skew between
// them must stay well below the TTL (seconds). Every operation is atomic
// across processes.
class LeaseRepository {
 public:
  virtual ~LeaseRepository() = default;
  // Takes or keeps the environment's lease for `instance` of `node` until
  // now_ms + ttl_ms: when it is free, expired (expires_at_ms <= now_ms), or
  // already this instance's. Taking it from another instance increments
  // the epoch (fencing token). Of concurrent claimers exactly one wins; the
  // others get conflict (field environment_id, the holder named).
  // not_found when the environment does not exist; invalid_argument for a
  // bad name, URL, instance or TTL (kMinLeaseTtlMs..kMaxLeaseTtlMs).
  virtual Result<EnvironmentLease> claim(std::int64_t environment_id, const std::string& node,
                                         const std::string& node_url,
                                         const std::string& instance, std::int64_t now_ms,
                                         std::int64_t ttl_ms) = 0;
  // Extends this instance's lease of that epoch to now_ms + ttl_ms; false
  // when it is no longer ours (taken over or released).
  virtual Result<bool> renew(std::int64_t environment_id, const std::string& instance,
                             std::int64_t epoch, std::int64_t now_ms, std::int64_t ttl_ms) = 0;
  // Gives the lease up (a clean stop); nothing happens when it is not ours.
  virtual Status release(std::int64_t environment_id, const std::string& instance) = 0;
  // Every lease (expired ones too), by environment id.
  virtual Result<std::vector<EnvironmentLease>> list() = 0;
};

class ScheduleRepository {
 public:
  virtual ~ScheduleRepository() = default;
  virtual Result<Slot> create_slot(const NewSlot& s) = 0;
  virtual Result<Slot> get_slot(std::int64_t id) = 0;
  // Slots of a study overlapping [from_ms, to_ms), by start time.
  virtual Result<std::vector<Slot>> list_slots(std::int64_t study_id, std::int64_t from_ms,
                                               std::int64_t to_ms) = 0;
  // conflict when the slot has appointments.
  virtual Status delete_slot(std::int64_t id) = 0;

  // Atomic booking: concurrent bookers of one slot (threads or processes):
  // exactly `capacity` win, the others get conflict. conflict too when the
  // user already booked this slot.
  virtual Result<Appointment> book_slot(std::int64_t slot_id, std::int64_t user_id,
                                        std::int64_t now_ms) = 0;
  virtual Status cancel_appointment(std::int64_t appointment_id) = 0;
  virtual Result<std::vector<Appointment>> appointments_of_slot(std::int64_t slot_id) = 0;
  virtual Result<std::vector<Appointment>> appointments_of_user(std::int64_t user_id) = 0;
  // The user's appointment in the study whose slot contains now_ms
  // (start_ms <= now_ms < end_ms), with its slot; not_found when none.
  virtual Result<std::pair<Appointment, Slot>> current_appointment(std::int64_t study_id,
                                                                   std::int64_t user_id,
                                                                   std::int64_t now_ms) = 0;

  // One-time participant links.
  virtual Result<ParticipantLink> create_link(std::int64_t study_id, const std::string& token_hash,
                                              std::int64_t now_ms,
                                              std::optional<std::int64_t> expires_at_ms) = 0;
  // Atomic single use: exactly one concurrent claimer wins. not_found when
  // absent or expired; conflict when already used.
  virtual Result<ParticipantLink> claim_link(const std::string& token_hash,
                                             std::optional<std::int64_t> user_id,
                                             std::int64_t now_ms) = 0;
  virtual Status set_link_user(std::int64_t link_id, std::int64_t user_id) = 0;
  virtual Status set_link_completion_code(std::int64_t link_id, const std::string& code) = 0;
  virtual Result<std::vector<ParticipantLink>> list_links(std::int64_t study_id) = 0;

  // Walk-in queue. conflict when the user already waits in this study.
  virtual Result<QueueEntry> join_queue(std::int64_t study_id, std::int64_t user_id,
                                        std::int64_t now_ms) = 0;
  virtual Result<QueueEntry> get_queue_entry(std::int64_t entry_id) = 0;
  // Waiting entries ahead of this one (0 = next); not_found unless waiting.
  virtual Result<std::int64_t> queue_position(std::int64_t entry_id) = 0;
  virtual Result<std::vector<QueueEntry>> waiting_entries(std::int64_t study_id) = 0;
  // Atomically hands environment_id to the oldest waiting entry of the
  // study; not_found when nobody waits.
  virtual Result<QueueEntry> assign_next(std::int64_t study_id, std::int64_t environment_id,
                                         std::int64_t now_ms) = 0;
  virtual Status leave_queue(std::int64_t entry_id, std::int64_t now_ms) = 0;
};

class SessionRepository {
 public:
  virtual ~SessionRepository() = default;
  // invalid_argument when the condition is not of the study.
  virtual Result<ParticipantSession> start(const NewParticipantSession& s) = 0;
  virtual Result<ParticipantSession> get(std::int64_t id) = 0;
  // Overwrites score and measures of an active session.
  virtual Status update_progress(std::int64_t id, std::int64_t score, const SessionMeasures& m) = 0;
  // conflict when already ended.
  virtual Status end(std::int64_t id, std::int64_t ended_at_ms, SessionStatus status,
                     std::optional<std::string> completion_code) = 0;
  // By start time then id; keyset paging on id.
  virtual Result<std::vector<ParticipantSession>> list_by_study(std::int64_t study_id,
                                                                std::int64_t after_id,
                                                                std::int64_t limit) = 0;
  virtual Result<std::vector<ParticipantSession>> list_by_user(std::int64_t user_id) = 0;
  virtual Result<std::int64_t> count_by_user_in_study(std::int64_t user_id,
                                                      std::int64_t study_id) = 0;
  // Best session score per user in the study, highest first, then earliest.
  virtual Result<std::vector<std::pair<std::int64_t, std::int64_t>>> leaderboard(
      std::int64_t study_id, std::int64_t limit) = 0;  // (user_id, score)
};

// The append-only event log: there is no update or delete (the SQLite
// backend also rejects them with triggers).
class EventLog {
 public:
  virtual ~EventLog() = default;
  virtual Result<std::int64_t> append(const NewEvent& e) = 0;  // returns the event id
  // In append order (id), ids > after_id.
  virtual Result<std::vector<Event>> list_session(std::int64_t session_id, std::int64_t after_id,
                                                  std::int64_t limit) = 0;
  // Events of every session of the study, in append order.
  virtual Result<std::vector<Event>> list_study(std::int64_t study_id, std::int64_t after_id,
                                                std::int64_t limit) = 0;
};

class DemonstrationRepository {
 public:
  virtual ~DemonstrationRepository() = default;
  // Demonstration and ground truth in one transaction; returns the id.
  virtual Result<std::int64_t> add(const NewDemonstration& d) = 0;
  virtual Result<Demonstration> get(std::int64_t id) = 0;  // decodes the blobs
  virtual Result<std::vector<DemonstrationSummary>> list(const DemonstrationFilter& f) = 0;
  virtual Result<std::int64_t> count(const DemonstrationFilter& f) = 0;
  virtual Status set_label(std::int64_t id, const std::string& label) = 0;
  // not_found when the demonstration has no ground truth.
  virtual Result<GroundTruth> ground_truth(std::int64_t id) = 0;
};

class ModelRepository {
 public:
  virtual ~ModelRepository() = default;
  virtual Result<ObjectModel> create_model(const NewObjectModel& m) = 0;
  virtual Result<ObjectModel> get_model(std::int64_t id) = 0;
  virtual Result<std::vector<ObjectModelSummary>> list_models() = 0;
  virtual Status update_model(std::int64_t id, const PointCloud& cloud,
                              const std::string& metadata_json, std::int64_t now_ms) = 0;
  virtual Status set_model_label(std::int64_t id, const std::string& label) = 0;
  // Deletes the model and its grasps (merge pairs referring to it are kept
  // with their reference cleared).
  virtual Status delete_model(std::int64_t id) = 0;

  virtual Result<ModelGrasp> add_grasp(const NewModelGrasp& g) = 0;
  virtual Result<std::vector<ModelGrasp>> list_grasps(std::int64_t model_id) = 0;
  // Atomic increment: attempts += 1, successes += success.
  virtual Result<ModelGrasp> record_grasp_attempt(std::int64_t grasp_id, bool success) = 0;
  virtual Status set_grasp_counts(std::int64_t grasp_id, std::int64_t attempts,
                                  std::int64_t successes) = 0;
  virtual Status set_grasp_pose(std::int64_t grasp_id, const Pose& pose) = 0;
  virtual Status delete_grasp(std::int64_t grasp_id) = 0;

  virtual Result<MergePair> add_merge_pair(const NewMergePair& p) = 0;
  virtual Result<MergePair> get_merge_pair(std::int64_t id) = 0;
  virtual Status set_merge_label(std::int64_t id, MergeLabel label, LabelSource source,
                                 std::int64_t now_ms) = 0;
  // label filter: null = all; by id, ids > after_id.
  virtual Result<std::vector<MergePair>> list_merge_pairs(std::optional<MergeLabel> label,
                                                          std::int64_t after_id,
                                                          std::int64_t limit) = 0;
};

class LearningRunRepository {
 public:
  virtual ~LearningRunRepository() = default;
  virtual Result<LearningRun> create(const NewLearningRun& r) = 0;
  virtual Result<LearningRun> get(std::int64_t id) = 0;
  // Newest first; without the report blob (report_text kept).
  virtual Result<std::vector<LearningRun>> list(std::int64_t limit) = 0;
  // Sets started_at_ms when moving to running.
  virtual Status set_status(std::int64_t id, RunStatus status, std::int64_t now_ms) = 0;
  virtual Status finish(std::int64_t id, RunStatus status, std::int64_t finished_at_ms,
                        const std::string& report_text,
                        const std::vector<std::uint8_t>& report_blob) = 0;
};

// The object library: immutable, versioned objects and named object sets.
class ObjectLibraryRepository {
 public:
  virtual ~ObjectLibraryRepository() = default;
  // Stores the object as the next version of its name (1 when new).
  virtual Result<LibraryObject> add_object(const NewLibraryObject& o) = 0;
  virtual Result<LibraryObject> get_object(std::int64_t id) = 0;
  // version null = the newest version of the name.
  virtual Result<LibraryObject> find_object(const std::string& name,
                                            std::optional<std::int64_t> version) = 0;
  // By name, then version.
  virtual Result<std::vector<LibraryObject>> list_objects() = 0;
  // In path order.
  virtual Result<std::vector<ObjectFile>> object_files(std::int64_t id) = 0;
  // n = 0..preview_count-1; not_found otherwise.
  virtual Result<std::vector<std::uint8_t>> object_preview(std::int64_t id, std::int64_t n) = 0;
  // conflict while any object set lists it (the message names the set and,
  // when there is one, an environment using that set).
  virtual Status delete_object(std::int64_t id) = 0;

  // invalid_argument (field "members[i]") when a member is not exactly one
  // of builtin / object_id; not_found when an object_id does not exist;
  // conflict when the name is taken.
  virtual Result<ObjectSet> create_set(const NewObjectSet& s) = 0;
  virtual Result<ObjectSet> get_set(std::int64_t id) = 0;
  virtual Result<ObjectSet> find_set(const std::string& name) = 0;
  virtual Result<std::vector<ObjectSet>> list_sets() = 0;  // by name
  // conflict while an environment's object_set names it.
  virtual Status delete_set(std::int64_t id) = 0;
};

// The facade. Repositories live as long as the Store.
class Store {
 public:
  virtual ~Store() = default;

  virtual UserRepository& users() = 0;
  virtual AuthRepository& auth() = 0;
  virtual StudyRepository& studies() = 0;
  virtual EnvironmentRepository& environments() = 0;
  virtual ScheduleRepository& schedule() = 0;
  virtual SessionRepository& sessions() = 0;
  virtual EventLog& events() = 0;
  virtual DemonstrationRepository& demonstrations() = 0;
  virtual ModelRepository& models() = 0;
  virtual LearningRunRepository& runs() = 0;
  virtual ObjectLibraryRepository& objects() = 0;
  virtual LeaseRepository& leases() = 0;

  // Runs body as one transaction: COMMIT when it returns ok, ROLLBACK (and
  // its error returned) otherwise. Nested calls become savepoints. Repository
  // calls inside body join the transaction.
  virtual Status transaction(const std::function<Status()>& body) = 0;

  // Highest applied migration.
  virtual Result<int> schema_version() = 0;
  // "ok" or the backend's list of problems.
  virtual Result<std::string> integrity_check() = 0;
  // Backend name: "sqlite" or "postgresql".
  virtual std::string backend() const = 0;
};

// Opens a store from a location string:
//   "sqlite:<path>" or a plain file path  -> the SQLite backend
//   "postgresql://..." or "postgres://..." -> the PostgreSQL backend
// Applies pending migrations. Options of either backend: open_store(location,
// StoreOptions) in pg_store.hpp; SQLite's in sqlite_store.hpp.
Result<std::unique_ptr<Store>> open_store(const std::string& location);

}  // namespace grasplab::storage
