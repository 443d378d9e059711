// Researcher-page routes (web issue, docs/api.md "Researcher pages"): one
// session and its event log, the study-wide event log, demonstrations with
// filters, a demonstration's cloud (compact binary) and head image, object
// models, learning runs, and merge-pair labelling. Every route is
// `researcher` (researchers and admins); lists are bounded (limit) and paged
// by id (after_id).
#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>

#include "app_impl.hpp"
#include "grasplab/storage/object_archive.hpp"

namespace grasplab::server {

namespace {

constexpr std::int64_t kMaxId = std::numeric_limits<std::int64_t>::max();
constexpr std::int64_t kMaxEventsPerPage = 1000;
constexpr std::int64_t kMaxRunsPerPage = 500;

// Optional positive id query parameter.
Result<std::optional<std::int64_t>> query_id(const HttpRequest& req, const char* name) {
  if (!req.query_param(name)) return std::optional<std::int64_t>{};
  auto v = query_int(req, name, 0, 1, kMaxId);
  if (!v) return v.error();
  return std::optional<std::int64_t>{*v};
}

json pose_json(const Pose& p) {
  return {{"position", {{"x", p.position.x}, {"y", p.position.y}, {"z", p.position.z}}},
          {"orientation",
           {{"w", p.orientation.w},
            {"x", p.orientation.x},
            {"y", p.orientation.y},
            {"z", p.orientation.z}}},
          {"frame", p.frame}};
}

// A stored payload is JSON by contract; an unreadable one is passed as text.
json payload_value(const std::string& text) {
  json j = json::parse(text, nullptr, false);
  if (j.is_discarded()) return json(text);
  return j;
}

json event_json(const storage::Event& e) {
  return {{"id", e.id},
          {"session_id", e.session_id ? json(*e.session_id) : json(nullptr)},
          {"time_ms", e.time_ms},
          {"type", e.type},
          {"payload", payload_value(e.payload_json)}};
}

json summary_json(const storage::DemonstrationSummary& d) {
  return {{"id", d.id},
          {"session_id", d.session_id},
          {"user_id", d.user_id},
          {"study_id", d.study_id},
          {"condition_id", d.condition_id},
          {"environment_id", d.environment_id},
          {"time_ms", d.time_ms},
          {"label", opt_json(d.label)},
          {"arm", std::string(storage::to_string(d.arm))},
          {"gripper_pose", pose_json(d.gripper_pose)},
          {"point_count", d.point_count},
          {"image_bytes", d.image_bytes}};
}

json run_json(const storage::LearningRun& r, bool with_report) {
  json j = {{"id", r.id},
            {"kind", r.kind},
            {"parameters", payload_value(r.parameters_json)},
            {"status", std::string(storage::to_string(r.status))},
            {"created_at_ms", r.created_at_ms},
            {"started_at_ms", r.started_at_ms ? json(*r.started_at_ms) : json(nullptr)},
            {"finished_at_ms", r.finished_at_ms ? json(*r.finished_at_ms) : json(nullptr)},
            {"report_blob_bytes", r.report_blob.size()}};
  if (with_report) j["report_text"] = r.report_text;
  return j;
}

json cloud_ref_json(const storage::CloudRef& c) {
  const std::string kind(storage::to_string(c.kind));
  return {{"kind", kind},
          {"id", c.id},
          {"cloud_path", std::string(c.kind == storage::CloudKind::model ? "/api/models/"
                                                                         : "/api/demonstrations/") +
                             std::to_string(c.id) + "/cloud"}};
}

// The recovered registration of cloud b onto cloud a: the pose (position in
// metres, unit quaternion w x y z, frame = a's cloud frame) and the same as a
// 4x4 row-major matrix M with p_a = M [p_b; 1]. null on pairs stored without
// one (databases written before schema v5).
json pair_transform_json(const std::optional<Pose>& b_to_a) {
  if (!b_to_a) return nullptr;
  const Pose& t = *b_to_a;
  Quaternion q = t.orientation;
  const double n = std::sqrt(q.w * q.w + q.x * q.x + q.y * q.y + q.z * q.z);
  if (n > 0) q = {q.w / n, q.x / n, q.y / n, q.z / n};
  const double r[3][3] = {
      {1 - 2 * (q.y * q.y + q.z * q.z), 2 * (q.x * q.y - q.w * q.z), 2 * (q.x * q.z + q.w * q.y)},
      {2 * (q.x * q.y + q.w * q.z), 1 - 2 * (q.x * q.x + q.z * q.z), 2 * (q.y * q.z - q.w * q.x)},
      {2 * (q.x * q.z - q.w * q.y), 2 * (q.y * q.z + q.w * q.x), 1 - 2 * (q.x * q.x + q.y * q.y)}};
  const double tr[3] = {t.position.x, t.position.y, t.position.z};
  json m = json::array();
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) m.push_back(r[i][j]);
    m.push_back(tr[i]);
  }
  for (double v : {0.0, 0.0, 0.0, 1.0}) m.push_back(v);
  json out = pose_json(t);
  out["matrix"] = m;
  return out;
}

json merge_pair_json(const storage::MergePair& p) {
  return {{"id", p.id},
          {"a", cloud_ref_json(p.a)},
          {"b", cloud_ref_json(p.b)},
          {"metrics", payload_value(p.metrics_json)},
          {"b_to_a", pair_transform_json(p.b_to_a)},
          {"label", std::string(storage::to_string(p.label))},
          {"source", std::string(storage::to_string(p.source))},
          {"created_at_ms", p.created_at_ms},
          {"updated_at_ms", p.updated_at_ms}};
}

// ---- compact binary cloud ---------------------------------------------------------
// The same layout as the WebSocket's object-cloud frame (docs/protocol.md §4,
// kind 2) with one object, so the pages decode both with one decoder:
// 32-byte GLBF header, uint16 count = 1, uint16 id = 0, uint32 n,
// float32 origin xyz (bounding-box centre), int16[3n] mm relative to the
// origin, uint8[3n] rgb. Points further than 32.767 m from the centre cannot
// be expressed: such a cloud is refused (invalid_argument), never wrapped.

void put_u8(std::string& out, std::uint8_t v) {
  out.push_back(static_cast<char>(v));
}
template <typename T>
void put_le(std::string& out, T v) {
  unsigned char b[sizeof(T)];
  std::memcpy(b, &v, sizeof(T));  // the project builds on little-endian hosts only
  out.append(reinterpret_cast<const char*>(b), sizeof(T));
}

Result<std::string> encode_cloud_binary(const PointCloud& cloud) {
  const std::size_t n = cloud.points.size();
  float lo[3] = {0, 0, 0}, hi[3] = {0, 0, 0};
  for (std::size_t i = 0; i < n; ++i) {
    const float v[3] = {cloud.points[i].x, cloud.points[i].y, cloud.points[i].z};
    for (int k = 0; k < 3; ++k) {
      if (i == 0 || v[k] < lo[k]) lo[k] = v[k];
      if (i == 0 || v[k] > hi[k]) hi[k] = v[k];
    }
  }
  float origin[3];
  for (int k = 0; k < 3; ++k) origin[k] = 0.5f * (lo[k] + hi[k]);
  const std::size_t payload = 2 + 2 + 4 + 12 + n * 6 + n * 3;
  std::string out;
  out.reserve(32 + payload);
  out.append("GLBF", 4);
  put_u8(out, 1);  // version
  put_u8(out, 2);  // kind: object clouds
  put_u8(out, 0);  // camera
  put_u8(out, 0);  // reserved
  put_le<std::uint32_t>(out, 1);
  put_le<double>(out, 0.0);
  put_le<std::uint64_t>(out, 0);
  put_le<std::uint32_t>(out, static_cast<std::uint32_t>(payload));
  put_le<std::uint16_t>(out, 1);
  put_le<std::uint16_t>(out, 0);
  put_le<std::uint32_t>(out, static_cast<std::uint32_t>(n));
  for (float o : origin) put_le<float>(out, o);
  for (const auto& p : cloud.points) {
    const float v[3] = {p.x, p.y, p.z};
    for (int k = 0; k < 3; ++k) {
      const double mm = std::round((static_cast<double>(v[k]) - origin[k]) * 1000.0);
      if (!(mm >= -32767.0 && mm <= 32767.0))
        return make_error("invalid_argument", "cloud extends beyond 32.767 m of its centre",
                          "cloud");
      put_le<std::int16_t>(out, static_cast<std::int16_t>(mm));
    }
  }
  for (const auto& p : cloud.points) {
    put_u8(out, p.r);
    put_u8(out, p.g);
    put_u8(out, p.b);
  }
  return out;
}

HttpResponse binary_reply(std::string body, std::string type) {
  HttpResponse r;
  r.content_type = std::move(type);
  r.body = std::move(body);
  r.set_header("Cache-Control", "private, max-age=300");
  return r;
}

// ---- sessions and events -------------------------------------------------------------

HttpResponse get_session(RequestContext& ctx) {
  TRY_ASSIGN(id, ctx.id("id"));
  TRY_ASSIGN(s, ctx.db().sessions().get(id));
  json j = session_json(s);
  if (auto c = ctx.db().studies().get_condition(s.condition_id); c.ok())
    j["condition"] = condition_json(*c);
  return json_reply(200, {{"session", j}});
}

HttpResponse session_events(RequestContext& ctx) {
  TRY_ASSIGN(id, ctx.id("id"));
  TRY_ASSIGN(after, query_int(ctx.req, "after_id", 0, 0, kMaxId));
  TRY_ASSIGN(limit, query_int(ctx.req, "limit", 200, 1, kMaxEventsPerPage));
  TRY_ASSIGN(s, ctx.db().sessions().get(id));
  TRY_ASSIGN(list, ctx.db().events().list_session(s.id, after, limit));
  json arr = json::array();
  for (const auto& e : list) arr.push_back(event_json(e));
  return json_reply(200, {{"events", arr}, {"session_id", s.id}});
}

HttpResponse study_events(RequestContext& ctx) {
  TRY_ASSIGN(id, ctx.id("id"));
  TRY_ASSIGN(after, query_int(ctx.req, "after_id", 0, 0, kMaxId));
  TRY_ASSIGN(limit, query_int(ctx.req, "limit", 200, 1, kMaxEventsPerPage));
  TRY_ASSIGN(study, ctx.db().studies().get_study(id));
  TRY_ASSIGN(list, ctx.db().events().list_study(study.id, after, limit));
  json arr = json::array();
  for (const auto& e : list) arr.push_back(event_json(e));
  return json_reply(200, {{"events", arr}, {"study_id", study.id}});
}

// ---- demonstrations -------------------------------------------------------------------

HttpResponse find_demonstrations(RequestContext& ctx) {
  storage::DemonstrationFilter f;
  TRY_ASSIGN(study, query_id(ctx.req, "study_id"));
  TRY_ASSIGN(session, query_id(ctx.req, "session_id"));
  TRY_ASSIGN(condition, query_id(ctx.req, "condition_id"));
  TRY_ASSIGN(user, query_id(ctx.req, "user_id"));
  TRY_ASSIGN(after, query_int(ctx.req, "after_id", 0, 0, kMaxId));
  TRY_ASSIGN(limit, query_int(ctx.req, "limit", 100, 1, 1000));
  f.study_id = study;
  f.session_id = session;
  f.condition_id = condition;
  f.user_id = user;
  if (auto label = ctx.req.query_param("label")) {
    if (label->empty() || label->size() > storage::kMaxLabel)
      return error_reply(422, "out_of_range",
                         "label must be 1.." + std::to_string(storage::kMaxLabel) + " bytes",
                         "label");
    f.label = *label;
  }
  f.after_id = after;
  f.limit = limit;
  TRY_ASSIGN(list, ctx.db().demonstrations().list(f));
  json arr = json::array();
  for (const auto& d : list) arr.push_back(summary_json(d));
  return json_reply(200, {{"demonstrations", arr}});
}

HttpResponse demonstration_cloud(RequestContext& ctx) {
  TRY_ASSIGN(id, ctx.id("id"));
  TRY_ASSIGN(d, ctx.db().demonstrations().get(id));
  TRY_ASSIGN(body, encode_cloud_binary(d.cloud));
  return binary_reply(std::move(body), "application/octet-stream");
}

HttpResponse demonstration_image(RequestContext& ctx) {
  TRY_ASSIGN(id, ctx.id("id"));
  TRY_ASSIGN(d, ctx.db().demonstrations().get(id));
  if (d.head_image_jpeg.empty())
    return error_reply(404, "not_found", "demonstration has no head image", "image");
  return binary_reply(std::string(d.head_image_jpeg.begin(), d.head_image_jpeg.end()),
                      "image/jpeg");
}

// ---- models and learning runs -----------------------------------------------------------

HttpResponse list_models(RequestContext& ctx) {
  TRY_ASSIGN(list, ctx.db().models().list_models());
  json arr = json::array();
  for (const auto& m : list)
    arr.push_back({{"id", m.id},
                   {"label", m.label},
                   {"parent_run_id", m.parent_run_id ? json(*m.parent_run_id) : json(nullptr)},
                   {"metadata", payload_value(m.metadata_json)},
                   {"point_count", m.point_count},
                   {"created_at_ms", m.created_at_ms},
                   {"updated_at_ms", m.updated_at_ms}});
  return json_reply(200, {{"models", arr}});
}

HttpResponse model_cloud(RequestContext& ctx) {
  TRY_ASSIGN(id, ctx.id("id"));
  TRY_ASSIGN(m, ctx.db().models().get_model(id));
  TRY_ASSIGN(body, encode_cloud_binary(m.cloud));
  return binary_reply(std::move(body), "application/octet-stream");
}

HttpResponse list_runs(RequestContext& ctx) {
  TRY_ASSIGN(limit, query_int(ctx.req, "limit", 100, 1, kMaxRunsPerPage));
  TRY_ASSIGN(list, ctx.db().runs().list(limit));
  json arr = json::array();
  for (const auto& r : list) arr.push_back(run_json(r, false));
  return json_reply(200, {{"runs", arr}});
}

HttpResponse get_run(RequestContext& ctx) {
  TRY_ASSIGN(id, ctx.id("id"));
  TRY_ASSIGN(r, ctx.db().runs().get(id));
  return json_reply(200, {{"run", run_json(r, true)}});
}

HttpResponse run_report_blob(RequestContext& ctx) {
  TRY_ASSIGN(id, ctx.id("id"));
  TRY_ASSIGN(r, ctx.db().runs().get(id));
  if (r.report_blob.empty())
    return error_reply(404, "not_found", "learning run has no report archive", "report");
  HttpResponse res = binary_reply(std::string(r.report_blob.begin(), r.report_blob.end()),
                                  "application/octet-stream");
  res.set_header("Content-Disposition",
                 "attachment; filename=\"learning_run_" + std::to_string(id) + "_report.bin\"");
  return res;
}

// ---- merge pairs ---------------------------------------------------------------------------

HttpResponse list_merge_pairs(RequestContext& ctx) {
  std::optional<storage::MergeLabel> label;
  if (auto l = ctx.req.query_param("label"); l && *l != "all") {
    auto parsed = storage::parse_merge_label(*l, "label");
    if (!parsed)
      return error_reply(422, "out_of_range", "label must be unknown, yes, no or all", "label");
    label = *parsed;
  }
  TRY_ASSIGN(after, query_int(ctx.req, "after_id", 0, 0, kMaxId));
  TRY_ASSIGN(limit, query_int(ctx.req, "limit", 100, 1, 1000));
  TRY_ASSIGN(list, ctx.db().models().list_merge_pairs(label, after, limit));
  json arr = json::array();
  for (const auto& p : list) arr.push_back(merge_pair_json(p));
  return json_reply(200, {{"merge_pairs", arr}});
}

HttpResponse get_merge_pair(RequestContext& ctx) {
  TRY_ASSIGN(id, ctx.id("id"));
  TRY_ASSIGN(p, ctx.db().models().get_merge_pair(id));
  return json_reply(200, {{"merge_pair", merge_pair_json(p)}});
}

HttpResponse label_merge_pair(RequestContext& ctx) {
  TRY_ASSIGN(id, ctx.id("id"));
  TRY_ASSIGN(b, JsonBody::parse(ctx.req.body, {"label"}));
  TRY_ASSIGN(text, b.string("label", 1, 16, true));
  auto label = storage::parse_merge_label(*text, "label");
  if (!label) return error_reply(422, "out_of_range", "label must be yes, no or unknown", "label");
  TRY_ASSIGN(existing, ctx.db().models().get_merge_pair(id));
  TRY_STATUS(ctx.db().models().set_merge_label(existing.id, *label,
                                               storage::LabelSource::researcher, ctx.now_ms()));
  TRY_ASSIGN(p, ctx.db().models().get_merge_pair(id));
  return json_reply(200, {{"merge_pair", merge_pair_json(p)}});
}

// POST /api/demonstrations/import?study=ID|NAME[&skip_bad=1][&dry_run=1]:
// the body is a .zip or .tar.gz of a folder of recorded demonstrations (a
// PCD + JSON per demonstration, docs/import.md).
constexpr std::size_t kMaxImportArchiveFiles = 4000;        // PCD + JSON + images
constexpr std::size_t kMaxImportArchiveBytes = 256u << 20;  // decompressed

Result<bool> query_flag(const HttpRequest& req, const char* name) {
  auto v = req.query_param(name);
  if (!v || v->empty() || *v == "0" || *v == "false") return false;
  if (*v == "1" || *v == "true") return true;
  return make_error("invalid_argument", std::string(name) + " must be 1 or 0", name);
}

HttpResponse import_demonstrations(RequestContext& ctx) {
  auto study = ctx.req.query_param("study");
  if (!study || study->empty())
    return error_reply(422, "invalid_argument",
                       "name the study to import into: ?study=ID or ?study=NAME", "study");
  TRY_ASSIGN(skip_bad, query_flag(ctx.req, "skip_bad"));
  TRY_ASSIGN(dry_run, query_flag(ctx.req, "dry_run"));
  if (!is_archive_content_type(ctx.req))
    return error_reply(415, "unsupported_media_type",
                       "the body is an archive: application/zip, application/gzip or "
                       "application/octet-stream",
                       "content-type");
  if (ctx.req.body.empty())
    return error_reply(422, "invalid_argument",
                       "the body is the archive (.zip or .tar.gz) of the recordings folder",
                       "archive");
  const auto& service = ctx.app.object_services.import_demonstrations;
  if (!service)
    return error_reply(503, "unavailable",
                       "importing demonstrations needs the live lab (grasplab serve)", "");
  storage::ArchiveLimits lim;
  lim.max_files = kMaxImportArchiveFiles;
  lim.max_entries = 2 * kMaxImportArchiveFiles;
  lim.max_total_bytes = kMaxImportArchiveBytes;
  lim.max_archive_bytes = kMaxImportArchiveBytes;
  const auto* data = reinterpret_cast<const std::uint8_t*>(ctx.req.body.data());
  Result<std::vector<storage::ObjectFile>> files =
      storage::read_object_archive({data, ctx.req.body.size()}, lim);
  if (!files) {
    Error e = files.error();
    if (e.code == "corrupt") e.code = "invalid_argument";
    return error_reply(e);
  }
  TRY_ASSIGN(r, service(ctx.db(), *files, *study, skip_bad, dry_run, ctx.now_ms()));
  json rejected = json::array();
  for (const auto& [file, why] : r.rejected) rejected.push_back({{"file", file}, {"reason", why}});
  json labels = json::object();
  for (const auto& [label, n] : r.per_label) labels[label] = n;
  json report = {{"files", r.files},
                 {"imported", r.imported},
                 {"would_import", r.would_import},
                 {"rejected", rejected},
                 {"study_id", r.study_id ? json(r.study_id) : json(nullptr)},
                 {"study_name", r.study_name},
                 {"per_label", labels},
                 {"dry_run", dry_run}};
  if (dry_run) return json_reply(200, {{"import", report}});
  if (!r.stored) {
    const std::string why = r.would_import == 0
                                ? "no demonstration of the upload could be imported"
                                : std::to_string(r.rejected.size()) +
                                      " files rejected, nothing imported (skip_bad=1 "
                                      "imports the others)";
    return json_reply(
        422, {{"error", {{"code", "invalid_argument"}, {"message", why}, {"field", "archive"}}},
              {"import", report}});
  }
  return json_reply(201, {{"import", report}});
}

}  // namespace

void register_research_routes(App::Impl& app) {
  auto& r = app.router;
  using A = Access;
  r.add("GET", "/api/sessions/{id}", A::researcher, "one participant session with its condition",
        get_session);
  r.add("GET", "/api/sessions/{id}/events", A::researcher,
        "event log of a session (JSON, paged by after_id)", session_events);
  r.add("GET", "/api/studies/{id}/event-log", A::researcher,
        "event log of a study (JSON, paged by after_id)", study_events);
  r.add("GET", "/api/demonstrations", A::researcher,
        "demonstrations filtered by study/session/condition/participant/label",
        find_demonstrations);
  r.add("POST", "/api/demonstrations/import", A::researcher,
        "import recorded demonstrations (an archive of PCD + JSON files, docs/import.md)",
        import_demonstrations);
  r.add("GET", "/api/demonstrations/{id}/cloud", A::researcher,
        "a demonstration's cloud (compact binary, GLBF kind 2)", demonstration_cloud);
  r.add("GET", "/api/demonstrations/{id}/image", A::researcher,
        "a demonstration's head camera image (JPEG)", demonstration_image);
  r.add("GET", "/api/models", A::researcher, "object models of the learning core", list_models);
  r.add("GET", "/api/models/{id}/cloud", A::researcher,
        "a model's cloud (compact binary, GLBF kind 2)", model_cloud);
  r.add("GET", "/api/learning/runs", A::researcher, "learning runs, newest first", list_runs);
  r.add("GET", "/api/learning/runs/{id}", A::researcher, "a learning run with its report text",
        get_run);
  r.add("GET", "/api/learning/runs/{id}/report", A::researcher,
        "a learning run's report archive (download)", run_report_blob);
  r.add("GET", "/api/merge-pairs", A::researcher,
        "merge-training pairs (?label=unknown|yes|no|all)", list_merge_pairs);
  r.add("GET", "/api/merge-pairs/{id}", A::researcher, "one merge-training pair", get_merge_pair);
  r.add("POST", "/api/merge-pairs/{id}/label", A::researcher,
        "record a researcher's yes/no label for a candidate merge", label_merge_pair);
}

}  // namespace grasplab::server
