#include "grasplab/storage/export.hpp"

#include <chrono>
#include <fstream>
#include <map>
#include <sstream>

#include <nlohmann/json.hpp>

#include "grasplab/core/pcd.hpp"
#include "tar_gz.hpp"

namespace grasplab::storage {
namespace {

using nlohmann::json;

#define GL_TRY_EXPORT(expr)                               \
  do {                                                    \
    if (auto _st = (expr); !_st.ok()) return _st.error(); \
  } while (0)

json pose_json(const Pose& p) {
  return {{"frame", p.frame},
          {"position", {{"x", p.position.x}, {"y", p.position.y}, {"z", p.position.z}}},
          {"orientation",
           {{"w", p.orientation.w},
            {"x", p.orientation.x},
            {"y", p.orientation.y},
            {"z", p.orientation.z}}}};
}

json pressure_json(const PressureArray& a) {
  return {{"rows", a.rows}, {"cols", a.cols}, {"values", a.values}, {"unit", "N"}};
}

std::string demo_base(std::int64_t id) {
  return "demonstration_" + std::to_string(id);
}

std::string opt_str(const std::optional<std::int64_t>& v) {
  return v ? std::to_string(*v) : std::string();
}

Status write_file(const std::filesystem::path& p, std::string_view content) {
  std::ofstream f(p, std::ios::binary | std::ios::trunc);
  if (!f) return make_error("io_error", "cannot create " + p.string());
  f.write(content.data(), static_cast<std::streamsize>(content.size()));
  f.flush();
  if (!f) return make_error("io_error", "cannot write " + p.string() + " (disk full?)");
  return ok_status();
}

// Every session of a study, paged.
Result<std::vector<ParticipantSession>> all_sessions(Store& store, std::int64_t study_id) {
  std::vector<ParticipantSession> out;
  std::int64_t after = 0;
  for (;;) {
    auto page = store.sessions().list_by_study(study_id, after, 1000);
    if (!page.ok()) return page.error();
    if (page->empty()) break;
    after = page->back().id;
    for (auto& s : *page) out.push_back(std::move(s));
  }
  return out;
}

const char* kCrlf = "\r\n";

}  // namespace

std::string csv_field(std::string_view s) {
  if (s.find_first_of(",\"\r\n") == std::string_view::npos) return std::string(s);
  std::string out = "\"";
  for (char c : s) {
    if (c == '"') out += '"';
    out += c;
  }
  out += '"';
  return out;
}

std::string demonstration_metadata_json(const Demonstration& d, const GroundTruth* truth) {
  const DemonstrationSummary& s = d.summary;
  json j = {{"format", "grasplab.demonstration.v1"},
            {"id", s.id},
            {"session_id", s.session_id},
            {"user_id", s.user_id},
            {"study_id", s.study_id},
            {"condition_id", s.condition_id},
            {"environment_id", s.environment_id},
            {"time_ms", s.time_ms},
            {"label", s.label ? json(*s.label) : json(nullptr)},
            {"arm", std::string(to_string(s.arm))},
            {"gripper_pose", pose_json(s.gripper_pose)},
            {"cloud",
             {{"file", demo_base(s.id) + ".pcd"},
              {"frame", d.cloud.frame},
              {"points", d.cloud.points.size()}}},
            {"left_finger", pressure_json(d.left_finger)},
            {"right_finger", pressure_json(d.right_finger)},
            {"head_image", d.head_image_jpeg.empty() ? json(nullptr)
                                                     : json{{"file", demo_base(s.id) + ".jpg"},
                                                            {"bytes", d.head_image_jpeg.size()}}}};
  if (truth) {
    j["ground_truth"] = {{"object_id", truth->object_id},
                         {"object_name", truth->object_name},
                         {"object_pose", pose_json(truth->object_pose)}};
  } else {
    j["ground_truth"] = nullptr;
  }
  return j.dump(2);
}

Status export_demonstration(Store& store, std::int64_t id, const std::filesystem::path& dir) {
  Result<Demonstration> d = store.demonstrations().get(id);
  if (!d.ok()) return d.error();
  Result<GroundTruth> truth = store.demonstrations().ground_truth(id);
  if (!truth.ok() && truth.error().code != "not_found") return truth.error();
  std::error_code ec;
  std::filesystem::create_directories(dir, ec);
  if (ec)
    return make_error("io_error", "cannot create directory " + dir.string() + ": " + ec.message());
  const std::string base = demo_base(id);
  GL_TRY_EXPORT(write_file(dir / (base + ".pcd"), encode_pcd_binary(d->cloud)));
  GL_TRY_EXPORT(write_file(dir / (base + ".json"),
                           demonstration_metadata_json(*d, truth.ok() ? &*truth : nullptr)));
  if (!d->head_image_jpeg.empty()) {
    const auto& img = d->head_image_jpeg;
    GL_TRY_EXPORT(
        write_file(dir / (base + ".jpg"),
                   std::string_view(reinterpret_cast<const char*>(img.data()), img.size())));
  }
  return ok_status();
}

// The participant records of a study by user id (platform ids, consent).
Result<std::map<std::int64_t, StudyParticipant>> participants_by_user(Store& store,
                                                                      std::int64_t study_id) {
  auto list = store.studies().list_participants(study_id);
  if (!list.ok()) return list.error();
  std::map<std::int64_t, StudyParticipant> out;
  for (auto& p : *list) out.emplace(p.user_id, std::move(p));
  return out;
}

// The platform columns of one user: platform, platform_pid,
// platform_study_id, platform_session_id (empty when the user has none).
std::string platform_columns(const std::map<std::int64_t, StudyParticipant>& by_user,
                             std::int64_t user_id) {
  auto it = by_user.find(user_id);
  if (it == by_user.end()) return ",,,";
  const StudyParticipant& p = it->second;
  return std::string(to_string(p.platform)) + ',' + csv_field(p.platform_pid.value_or("")) + ',' +
         csv_field(p.platform_study_id.value_or("")) + ',' +
         csv_field(p.platform_session_id.value_or(""));
}

Status export_events_csv(Store& store, std::int64_t study_id, std::ostream& out) {
  Result<Study> study = store.studies().get_study(study_id);
  if (!study.ok()) return study.error();
  auto sessions = all_sessions(store, study_id);
  if (!sessions.ok()) return sessions.error();
  std::map<std::int64_t, const ParticipantSession*> by_id;
  for (const auto& s : *sessions) by_id[s.id] = &s;
  auto people = participants_by_user(store, study_id);
  if (!people.ok()) return people.error();
  out << "event_id,session_id,user_id,condition_id,time_ms,type,payload_json,platform_pid" << kCrlf;
  std::int64_t after = 0;
  for (;;) {
    auto page = store.events().list_study(study_id, after, 5000);
    if (!page.ok()) return page.error();
    if (page->empty()) break;
    after = page->back().id;
    for (const Event& e : *page) {
      const ParticipantSession* s = e.session_id ? by_id[*e.session_id] : nullptr;
      out << e.id << ',' << opt_str(e.session_id) << ',' << (s ? std::to_string(s->user_id) : "")
          << ',' << (s ? std::to_string(s->condition_id) : "") << ',' << e.time_ms << ','
          << csv_field(e.type) << ',' << csv_field(e.payload_json) << ',';
      if (s) {
        auto p = people->find(s->user_id);
        if (p != people->end()) out << csv_field(p->second.platform_pid.value_or(""));
      }
      out << kCrlf;
    }
  }
  out.flush();
  if (!out) return make_error("io_error", "writing the events CSV failed");
  return ok_status();
}

Status export_participant_metrics_csv(Store& store, std::int64_t study_id, std::ostream& out) {
  Result<Study> study = store.studies().get_study(study_id);
  if (!study.ok()) return study.error();
  auto conditions = store.studies().list_conditions(study_id);
  if (!conditions.ok()) return conditions.error();
  std::map<std::int64_t, Condition> cond;
  for (const auto& c : *conditions) cond[c.id] = c;
  auto sessions = all_sessions(store, study_id);
  if (!sessions.ok()) return sessions.error();
  auto people = participants_by_user(store, study_id);
  if (!people.ok()) return people.error();

  struct Row {
    std::int64_t condition_id = 0;
    std::int64_t sessions = 0;
    SessionMeasures m;
    std::int64_t best = 0;
  };
  std::map<std::int64_t, Row> rows;  // by user id
  for (const auto& s : *sessions) {
    auto [it, fresh] = rows.try_emplace(s.user_id);
    Row& r = it->second;
    if (fresh) {
      r.condition_id = s.condition_id;
      r.best = s.score;
    }
    r.sessions += 1;
    r.m.successful_pickups += s.measures.successful_pickups;
    r.m.failed_pickups += s.measures.failed_pickups;
    r.m.successful_placements += s.measures.successful_placements;
    r.m.failed_placements += s.measures.failed_placements;
    r.best = std::max(r.best, s.score);
  }
  out << "user_id,username,condition_id,condition_name,feedback_level,sessions,"
         "successful_pickups,failed_pickups,successful_placements,failed_placements,"
         "correct_placement_rate,best_score,platform,platform_pid,platform_study_id,"
         "platform_session_id,consent"
      << kCrlf;
  for (const auto& [user_id, r] : rows) {
    Result<User> u = store.users().get(user_id);
    const std::string username = u.ok() ? u->username : "";
    auto c = cond.find(r.condition_id);
    const std::int64_t placed = r.m.successful_placements + r.m.failed_placements;
    std::string rate;
    if (placed > 0) {
      std::ostringstream s;
      s.precision(4);
      s << std::fixed << static_cast<double>(r.m.successful_placements) / placed;
      rate = s.str();
    }
    out << user_id << ',' << csv_field(username) << ',' << r.condition_id << ','
        << csv_field(c != cond.end() ? c->second.name : "") << ','
        << (c != cond.end() ? to_string(c->second.feedback) : "") << ',' << r.sessions << ','
        << r.m.successful_pickups << ',' << r.m.failed_pickups << ',' << r.m.successful_placements
        << ',' << r.m.failed_placements << ',' << rate << ',' << r.best << ','
        << platform_columns(*people, user_id) << ',';
    if (auto p = people->find(user_id); p != people->end()) out << to_string(p->second.consent);
    out << kCrlf;
  }
  out.flush();
  if (!out) return make_error("io_error", "writing the metrics CSV failed");
  return ok_status();
}

Status export_study_archive(Store& store, std::int64_t study_id, std::ostream& out) {
  Result<Study> study = store.studies().get_study(study_id);
  if (!study.ok()) return study.error();
  auto conditions = store.studies().list_conditions(study_id);
  if (!conditions.ok()) return conditions.error();
  auto sessions = all_sessions(store, study_id);
  if (!sessions.ok()) return sessions.error();

  using namespace std::chrono;
  const std::int64_t now_s = duration_cast<seconds>(system_clock::now().time_since_epoch()).count();
  const std::string root = "study_" + std::to_string(study_id) + "/";
  detail::TarGzWriter tar(out);
  GL_TRY_EXPORT(tar.add_directory(root, now_s));

  // study.json
  json sj = {{"format", "grasplab.study.v1"},
             {"id", study->id},
             {"name", study->name},
             {"description", study->description},
             {"start_ms", study->start_ms ? json(*study->start_ms) : json(nullptr)},
             {"end_ms", study->end_ms ? json(*study->end_ms) : json(nullptr)},
             {"session_length_s", study->session_length_s},
             {"repeatable", study->repeatable},
             {"anonymous_allowed", study->anonymous_allowed},
             {"status", std::string(to_string(study->status))},
             {"created_at_ms", study->created_at_ms},
             {"platform", std::string(to_string(study->platform))},
             {"completion_redirect", study->completion_redirect},
             {"repeat_rule", std::string(to_string(study->repeat_rule))},
             {"consent_text", study->consent_text},
             {"open_link", study->open_token.has_value()},
             {"sessions", sessions->size()}};
  json cj = json::array();
  std::ostringstream conds;
  conds << "condition_id,name,feedback_level,interface_layout" << kCrlf;
  for (const auto& c : *conditions) {
    cj.push_back({{"id", c.id},
                  {"name", c.name},
                  {"feedback_level", std::string(to_string(c.feedback))},
                  {"interface_layout", c.interface_layout}});
    conds << c.id << ',' << csv_field(c.name) << ',' << to_string(c.feedback) << ','
          << csv_field(c.interface_layout) << kCrlf;
  }
  sj["conditions"] = cj;
  GL_TRY_EXPORT(tar.add_file(root + "study.json", sj.dump(2), now_s));
  GL_TRY_EXPORT(tar.add_file(root + "conditions.csv", conds.str(), now_s));

  auto people = participants_by_user(store, study_id);
  if (!people.ok()) return people.error();
  std::ostringstream sess;
  sess << "session_id,user_id,condition_id,environment_id,slot_id,started_at_ms,ended_at_ms,"
          "status,score,successful_pickups,failed_pickups,successful_placements,"
          "failed_placements,completion_code,platform,platform_pid,platform_study_id,"
          "platform_session_id"
       << kCrlf;
  for (const auto& s : *sessions) {
    sess << s.id << ',' << s.user_id << ',' << s.condition_id << ',' << s.environment_id << ','
         << opt_str(s.slot_id) << ',' << s.started_at_ms << ',' << opt_str(s.ended_at_ms) << ','
         << to_string(s.status) << ',' << s.score << ',' << s.measures.successful_pickups << ','
         << s.measures.failed_pickups << ',' << s.measures.successful_placements << ','
         << s.measures.failed_placements << ',' << csv_field(s.completion_code.value_or("")) << ','
         << platform_columns(*people, s.user_id) << kCrlf;
  }
  GL_TRY_EXPORT(tar.add_file(root + "sessions.csv", sess.str(), now_s));

  // participants.csv: every participant record, also those without a
  // session (declined consent, still waiting)
  std::ostringstream parts;
  parts << "user_id,platform,platform_pid,platform_study_id,platform_session_id,attempt,consent,"
           "consent_at_ms,created_at_ms"
        << kCrlf;
  for (const auto& [uid, p] : *people)
    parts << uid << ',' << platform_columns(*people, uid) << ',' << p.attempt << ','
          << to_string(p.consent) << ',' << opt_str(p.consent_at_ms) << ',' << p.created_at_ms
          << kCrlf;
  GL_TRY_EXPORT(tar.add_file(root + "participants.csv", parts.str(), now_s));

  std::ostringstream events;
  GL_TRY_EXPORT(export_events_csv(store, study_id, events));
  GL_TRY_EXPORT(tar.add_file(root + "events.csv", events.str(), now_s));
  std::ostringstream metrics;
  GL_TRY_EXPORT(export_participant_metrics_csv(store, study_id, metrics));
  GL_TRY_EXPORT(tar.add_file(root + "metrics.csv", metrics.str(), now_s));

  // demonstrations, one at a time (blobs are not all held in memory)
  const std::string demo_dir = root + "demonstrations/";
  GL_TRY_EXPORT(tar.add_directory(demo_dir, now_s));
  DemonstrationFilter f;
  f.study_id = study_id;
  f.limit = 500;
  for (;;) {
    auto page = store.demonstrations().list(f);
    if (!page.ok()) return page.error();
    if (page->empty()) break;
    f.after_id = page->back().id;
    for (const auto& summary : *page) {
      Result<Demonstration> d = store.demonstrations().get(summary.id);
      if (!d.ok()) return d.error();
      Result<GroundTruth> truth = store.demonstrations().ground_truth(summary.id);
      if (!truth.ok() && truth.error().code != "not_found") return truth.error();
      const std::string base = demo_dir + demo_base(summary.id);
      const std::int64_t mtime = summary.time_ms / 1000;
      GL_TRY_EXPORT(tar.add_file(base + ".pcd", encode_pcd_binary(d->cloud), mtime));
      GL_TRY_EXPORT(tar.add_file(
          base + ".json", demonstration_metadata_json(*d, truth.ok() ? &*truth : nullptr), mtime));
      if (!d->head_image_jpeg.empty()) {
        const auto& img = d->head_image_jpeg;
        GL_TRY_EXPORT(tar.add_file(
            base + ".jpg", std::string_view(reinterpret_cast<const char*>(img.data()), img.size()),
            mtime));
      }
    }
  }
  return tar.finish();
}

Status export_study_archive(Store& store, std::int64_t study_id,
                            const std::filesystem::path& tar_gz_path) {
  // Write to a temporary name and rename, so a failed export leaves no
  // half-written archive under the final name.
  const std::filesystem::path tmp = tar_gz_path.string() + ".partial";
  {
    std::ofstream f(tmp, std::ios::binary | std::ios::trunc);
    if (!f) return make_error("io_error", "cannot create " + tmp.string());
    Status st = export_study_archive(store, study_id, f);
    f.close();
    if (!st.ok() || !f) {
      std::error_code ec;
      std::filesystem::remove(tmp, ec);
      return st.ok() ? make_error("io_error", "cannot write " + tmp.string()) : st;
    }
  }
  std::error_code ec;
  std::filesystem::rename(tmp, tar_gz_path, ec);
  if (ec)
    return make_error("io_error", "cannot rename to " + tar_gz_path.string() + ": " + ec.message());
  return ok_status();
}

}  // namespace grasplab::storage
