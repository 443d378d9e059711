// PostgreSQL repositories: demonstrations, object models, grasps, merge pairs,
// learning runs.
#include <string>

#include "pg_repos.hpp"
#include "validate.hpp"

namespace grasplab::storage::detail::pg {
namespace {

// Pose columns are always (frame, px, py, pz, qw, qx, qy, qz).
void bind_pose(Stmt& s, int first, const Pose& p) {
  s.bind(first, p.frame);
  s.bind(first + 1, p.position.x).bind(first + 2, p.position.y).bind(first + 3, p.position.z);
  s.bind(first + 4, p.orientation.w).bind(first + 5, p.orientation.x);
  s.bind(first + 6, p.orientation.y).bind(first + 7, p.orientation.z);
}

Pose read_pose(const Stmt& s, int first) {
  Pose p;
  p.frame = s.text(first);
  p.position = {s.f64(first + 1), s.f64(first + 2), s.f64(first + 3)};
  p.orientation = {s.f64(first + 4), s.f64(first + 5), s.f64(first + 6), s.f64(first + 7)};
  return p;
}

constexpr const char* kDemoSummary =
    "SELECT id, session_id, user_id, study_id, condition_id, environment_id, time_ms, label, "
    "arm, pose_frame, px, py, pz, qw, qx, qy, qz, point_count, image_bytes";

Result<DemonstrationSummary> read_demo_summary(Stmt& s) {
  DemonstrationSummary d;
  d.id = s.i64(0);
  d.session_id = s.i64(1);
  d.user_id = s.i64(2);
  d.study_id = s.i64(3);
  d.condition_id = s.i64(4);
  d.environment_id = s.i64(5);
  d.time_ms = s.i64(6);
  d.label = s.opt_text(7);
  Result<Arm> arm = parse_arm(s.text(8));
  if (!arm.ok()) return make_error("corrupt", "stored arm is invalid");
  d.arm = *arm;
  d.gripper_pose = read_pose(s, 9);
  d.point_count = s.i64(17);
  d.image_bytes = s.i64(18);
  return d;
}

// WHERE clause of a demonstration filter; binds start at 1 in this order.
std::string demo_where(const DemonstrationFilter& f) {
  std::string w = " WHERE id > ?";
  if (f.study_id) w += " AND study_id = ?";
  if (f.session_id) w += " AND session_id = ?";
  if (f.condition_id) w += " AND condition_id = ?";
  if (f.user_id) w += " AND user_id = ?";
  if (f.label) w += " AND label = ?";
  if (f.only_labelled) w += " AND label IS NOT NULL";
  return w;
}
int bind_demo_filter(Stmt& s, const DemonstrationFilter& f) {
  int i = 1;
  s.bind(i++, f.after_id);
  if (f.study_id) s.bind(i++, *f.study_id);
  if (f.session_id) s.bind(i++, *f.session_id);
  if (f.condition_id) s.bind(i++, *f.condition_id);
  if (f.user_id) s.bind(i++, *f.user_id);
  if (f.label) s.bind(i++, *f.label);
  return i;
}

class PgDemonstrations final : public DemonstrationRepository {
 public:
  explicit PgDemonstrations(Db& db) : db_(db) {}

  Result<std::int64_t> add(const NewDemonstration& d) override {
    GL_TRY(check_id("session_id", d.session_id));
    GL_TRY(check_opt_text("label", d.label, 1, kMaxLabel));
    GL_TRY(check_pose("gripper_pose", d.gripper_pose));
    GL_TRY(check_pressure("left_finger", d.left_finger));
    GL_TRY(check_pressure("right_finger", d.right_finger));
    GL_TRY(check_cloud("cloud", d.cloud));
    GL_TRY(check_jpeg("head_image_jpeg", d.head_image_jpeg));
    if (d.ground_truth) {
      GL_TRY(check_text("ground_truth.object_id", d.ground_truth->object_id, 1, kMaxName));
      GL_TRY(check_text("ground_truth.object_name", d.ground_truth->object_name, 1, kMaxName));
      GL_TRY(check_pose("ground_truth.object_pose", d.ground_truth->object_pose));
    }
    // Encode outside the lock: the blobs are the expensive part.
    const std::vector<std::uint8_t> cloud = encode_cloud_blob(d.cloud);
    const std::vector<std::uint8_t> left = encode_pressure_blob(d.left_finger);
    const std::vector<std::uint8_t> right = encode_pressure_blob(d.right_finger);
    GL_LOCK(db_);
    return db_.write("add demonstration", [&]() -> Result<std::int64_t> {
      // One round trip: the session's user, study, condition and environment
      // are read by the INSERT itself, and RETURNING gives the id (no
      // separate SELECT of the session, no lastval()). No row = no session.
      auto given = [](std::int64_t v) {
        return v ? std::optional<std::int64_t>(v) : std::optional<std::int64_t>();
      };
      PG_PREPARE(s, db_,
                 "INSERT INTO demonstrations(session_id, user_id, study_id, condition_id, "
                 "environment_id, time_ms, label, arm, pose_frame, px, py, pz, qw, qx, qy, qz, "
                 "point_count, image_bytes, left_pressure, right_pressure, cloud, head_image) "
                 "SELECT s.id, COALESCE(?::bigint, s.user_id), s.study_id, "
                 "COALESCE(?::bigint, s.condition_id), COALESCE(?::bigint, s.environment_id), "
                 "?::bigint, ?::text, ?::text, ?::text, ?::float8, ?::float8, ?::float8, "
                 "?::float8, ?::float8, ?::float8, ?::float8, ?::bigint, ?::bigint, ?::bytea, "
                 "?::bytea, ?::bytea, ?::bytea FROM participant_sessions s WHERE s.id = ?::bigint "
                 "RETURNING id");
      s.bind(1, given(d.user_id)).bind(2, given(d.condition_id)).bind(3, given(d.environment_id));
      s.bind(4, d.time_ms).bind(5, d.label).bind(6, to_string(d.arm));
      bind_pose(s, 7, d.gripper_pose);
      s.bind(15, static_cast<std::int64_t>(d.cloud.points.size()));
      s.bind(16, static_cast<std::int64_t>(d.head_image_jpeg.size()));
      s.bind_blob(17, left).bind_blob(18, right).bind_blob(19, cloud);
      s.bind_blob(20, d.head_image_jpeg);
      s.bind(21, d.session_id);
      Result<bool> row = s.step("add demonstration");
      if (!row.ok()) {
        Error e = row.error();
        if (e.code == "not_found") e.message = "the user, condition or environment does not exist";
        return e;
      }
      if (!*row)
        return make_error("not_found",
                          "session " + std::to_string(d.session_id) + " does not exist",
                          "session_id");
      const std::int64_t id = s.i64(0);
      if (d.ground_truth) {
        PG_PREPARE(g, db_,
                   "INSERT INTO demonstration_ground_truth(demonstration_id, object_id, "
                   "object_name, pose_frame, px, py, pz, qw, qx, qy, qz) "
                   "VALUES(?,?,?,?,?,?,?,?,?,?,?)");
        g.bind(1, id).bind(2, d.ground_truth->object_id).bind(3, d.ground_truth->object_name);
        bind_pose(g, 4, d.ground_truth->object_pose);
        GL_TRY(g.run("add ground truth"));
      }
      return id;
    });
  }

  Result<Demonstration> get(std::int64_t id) override {
    GL_LOCK(db_);
    static const std::string q = std::string(kDemoSummary) +
                                 ", left_pressure, right_pressure, cloud, head_image "
                                 "FROM demonstrations WHERE id = ?";
    PG_PREPARE(s, db_, q.c_str());
    s.bind(1, id);
    Result<bool> row = s.step("read demonstration");
    if (!row.ok()) return row.error();
    if (!*row)
      return make_error("not_found", "demonstration " + std::to_string(id) + " does not exist",
                        "demonstration_id");
    Result<DemonstrationSummary> sum = read_demo_summary(s);
    if (!sum.ok()) return sum.error();
    Demonstration d;
    d.summary = std::move(*sum);
    Result<PressureArray> left = decode_pressure_blob(s.blob(19));
    if (!left.ok()) return left.error();
    Result<PressureArray> right = decode_pressure_blob(s.blob(20));
    if (!right.ok()) return right.error();
    Result<PointCloud> cloud = decode_cloud_blob(s.blob(21));
    if (!cloud.ok()) return cloud.error();
    d.left_finger = std::move(*left);
    d.right_finger = std::move(*right);
    d.cloud = std::move(*cloud);
    d.head_image_jpeg = s.blob(22);
    return d;
  }

  Result<std::vector<DemonstrationSummary>> list(const DemonstrationFilter& f) override {
    GL_TRY(check_limit(f.limit));
    GL_LOCK(db_);
    const std::string q =
        std::string(kDemoSummary) + " FROM demonstrations" + demo_where(f) + " ORDER BY id LIMIT ?";
    PG_PREPARE(s, db_, q.c_str());
    const int next = bind_demo_filter(s, f);
    s.bind(next, f.limit);
    std::vector<DemonstrationSummary> out;
    for (;;) {
      Result<bool> row = s.step("list demonstrations");
      if (!row.ok()) return row.error();
      if (!*row) break;
      Result<DemonstrationSummary> d = read_demo_summary(s);
      if (!d.ok()) return d.error();
      out.push_back(std::move(*d));
    }
    return out;
  }

  Result<std::int64_t> count(const DemonstrationFilter& f) override {
    GL_LOCK(db_);
    const std::string q = "SELECT count(*) FROM demonstrations" + demo_where(f);
    PG_PREPARE(s, db_, q.c_str());
    bind_demo_filter(s, f);
    Result<bool> row = s.step("count demonstrations");
    if (!row.ok()) return row.error();
    return s.i64(0);
  }

  Status set_label(std::int64_t id, const std::string& label) override {
    GL_TRY(check_text("label", label, 1, kMaxLabel));
    GL_LOCK(db_);
    return db_.write("set demonstration label", [&]() -> Status {
      PG_PREPARE(s, db_, "UPDATE demonstrations SET label = ? WHERE id = ?");
      s.bind(1, label).bind(2, id);
      GL_TRY(s.run("set demonstration label"));
      if (db_.changes() == 0)
        return make_error("not_found", "demonstration " + std::to_string(id) + " does not exist",
                          "demonstration_id");
      return ok_status();
    });
  }

  Result<GroundTruth> ground_truth(std::int64_t id) override {
    GL_LOCK(db_);
    PG_PREPARE(s, db_,
               "SELECT object_id, object_name, pose_frame, px, py, pz, qw, qx, qy, qz "
               "FROM demonstration_ground_truth WHERE demonstration_id = ?");
    s.bind(1, id);
    Result<bool> row = s.step("read ground truth");
    if (!row.ok()) return row.error();
    if (!*row) return not_found("demonstration " + std::to_string(id) + " has no ground truth");
    GroundTruth g;
    g.object_id = s.text(0);
    g.object_name = s.text(1);
    g.object_pose = read_pose(s, 2);
    return g;
  }

 private:
  Db& db_;
};

constexpr const char* kModelSummary =
    "SELECT id, label, parent_run_id, metadata_json, point_count, created_at_ms, updated_at_ms";

ObjectModelSummary read_model_summary(const Stmt& s) {
  ObjectModelSummary m;
  m.id = s.i64(0);
  m.label = s.text(1);
  m.parent_run_id = s.opt_i64(2);
  m.metadata_json = s.text(3);
  m.point_count = s.i64(4);
  m.created_at_ms = s.i64(5);
  m.updated_at_ms = s.i64(6);
  return m;
}

constexpr const char* kGraspSelect =
    "SELECT id, model_id, arm, pose_frame, px, py, pz, qw, qx, qy, qz, attempts, successes, "
    "source_demonstration_id FROM model_grasps";

Result<ModelGrasp> read_grasp(const Stmt& s) {
  ModelGrasp g;
  g.id = s.i64(0);
  g.model_id = s.i64(1);
  Result<Arm> arm = parse_arm(s.text(2));
  if (!arm.ok()) return make_error("corrupt", "stored arm is invalid");
  g.arm = *arm;
  g.pose = read_pose(s, 3);
  g.attempts = s.i64(11);
  g.successes = s.i64(12);
  g.source_demonstration_id = s.opt_i64(13);
  return g;
}

constexpr const char* kPairSelect =
    "SELECT id, a_kind, coalesce(a_demonstration_id, a_model_id, 0), b_kind, "
    "coalesce(b_demonstration_id, b_model_id, 0), metrics_json, label, source, created_at_ms, "
    "updated_at_ms, b_to_a_frame, b_to_a_px, b_to_a_py, b_to_a_pz, b_to_a_qw, b_to_a_qx, "
    "b_to_a_qy, b_to_a_qz FROM merge_pairs";

Result<MergePair> read_pair(const Stmt& s) {
  MergePair p;
  p.id = s.i64(0);
  Result<CloudKind> ak = parse_cloud_kind(s.text(1));
  Result<CloudKind> bk = parse_cloud_kind(s.text(3));
  Result<MergeLabel> label = parse_merge_label(s.text(6));
  Result<LabelSource> source = parse_label_source(s.text(7));
  if (!ak.ok() || !bk.ok() || !label.ok() || !source.ok())
    return make_error("corrupt", "stored merge pair has an invalid enum value");
  p.a = {*ak, s.i64(2)};
  p.b = {*bk, s.i64(4)};
  p.metrics_json = s.text(5);
  p.label = *label;
  p.source = *source;
  p.created_at_ms = s.i64(8);
  p.updated_at_ms = s.i64(9);
  if (!s.is_null(10)) p.b_to_a = read_pose(s, 10);
  return p;
}

Status check_grasp_counts(std::int64_t attempts, std::int64_t successes) {
  GL_TRY(check_range("attempts", attempts, 0, 1'000'000'000));
  GL_TRY(check_range("successes", successes, 0, attempts));
  return ok_status();
}

class PgModels final : public ModelRepository {
 public:
  explicit PgModels(Db& db) : db_(db) {}

  Result<ObjectModel> create_model(const NewObjectModel& m) override {
    GL_TRY(check_text("label", m.label, 1, kMaxLabel));
    GL_TRY(check_cloud("cloud", m.cloud));
    GL_TRY(check_opt_id("parent_run_id", m.parent_run_id));
    GL_TRY(check_json("metadata_json", m.metadata_json, kMaxJson));
    const std::vector<std::uint8_t> blob = encode_cloud_blob(m.cloud);
    GL_LOCK(db_);
    return db_.write("create object model", [&]() -> Result<ObjectModel> {
      PG_PREPARE(s, db_,
                 "INSERT INTO object_models(label, parent_run_id, metadata_json, point_count, "
                 "created_at_ms, updated_at_ms, cloud) VALUES(?,?,?,?,?,?,?)");
      s.bind(1, m.label).bind(2, m.parent_run_id).bind(3, m.metadata_json);
      s.bind(4, static_cast<std::int64_t>(m.cloud.points.size()));
      s.bind(5, m.created_at_ms).bind(6, m.created_at_ms).bind_blob(7, blob);
      if (Status st = s.run("create object model"); !st.ok()) {
        Error e = st.error();
        if (e.code == "not_found") {
          e.message = "learning run does not exist";
          e.field = "parent_run_id";
        }
        return e;
      }
      return model_locked(db_.last_insert_id());
    });
  }

  Result<ObjectModel> get_model(std::int64_t id) override {
    GL_LOCK(db_);
    return model_locked(id);
  }

  Result<std::vector<ObjectModelSummary>> list_models() override {
    GL_LOCK(db_);
    static const std::string q = std::string(kModelSummary) + " FROM object_models ORDER BY id";
    PG_PREPARE(s, db_, q.c_str());
    std::vector<ObjectModelSummary> out;
    for (;;) {
      Result<bool> row = s.step("list object models");
      if (!row.ok()) return row.error();
      if (!*row) break;
      out.push_back(read_model_summary(s));
    }
    return out;
  }

  Status update_model(std::int64_t id, const PointCloud& cloud, const std::string& metadata_json,
                      std::int64_t now_ms) override {
    GL_TRY(check_cloud("cloud", cloud));
    GL_TRY(check_json("metadata_json", metadata_json, kMaxJson));
    const std::vector<std::uint8_t> blob = encode_cloud_blob(cloud);
    GL_LOCK(db_);
    return db_.write("update object model", [&]() -> Status {
      PG_PREPARE(s, db_,
                 "UPDATE object_models SET cloud = ?, point_count = ?, metadata_json = ?, "
                 "updated_at_ms = ? WHERE id = ?");
      s.bind_blob(1, blob).bind(2, static_cast<std::int64_t>(cloud.points.size()));
      s.bind(3, metadata_json).bind(4, now_ms).bind(5, id);
      GL_TRY(s.run("update object model"));
      return changed("object model", id);
    });
  }

  Status set_model_label(std::int64_t id, const std::string& label) override {
    GL_TRY(check_text("label", label, 1, kMaxLabel));
    GL_LOCK(db_);
    return db_.write("set model label", [&]() -> Status {
      PG_PREPARE(s, db_, "UPDATE object_models SET label = ? WHERE id = ?");
      s.bind(1, label).bind(2, id);
      GL_TRY(s.run("set model label"));
      return changed("object model", id);
    });
  }

  Status delete_model(std::int64_t id) override {
    GL_LOCK(db_);
    return db_.write("delete object model", [&]() -> Status {
      PG_PREPARE(s, db_, "DELETE FROM object_models WHERE id = ?");
      s.bind(1, id);
      GL_TRY(s.run("delete object model"));
      return changed("object model", id);
    });
  }

  Result<ModelGrasp> add_grasp(const NewModelGrasp& g) override {
    GL_TRY(check_id("model_id", g.model_id));
    GL_TRY(check_pose("pose", g.pose));
    GL_TRY(check_grasp_counts(g.attempts, g.successes));
    GL_TRY(check_opt_id("source_demonstration_id", g.source_demonstration_id));
    GL_LOCK(db_);
    return db_.write("add model grasp", [&]() -> Result<ModelGrasp> {
      PG_PREPARE(s, db_,
                 "INSERT INTO model_grasps(model_id, arm, pose_frame, px, py, pz, qw, qx, qy, qz, "
                 "attempts, successes, source_demonstration_id) VALUES(?,?,?,?,?,?,?,?,?,?,?,?,?)");
      s.bind(1, g.model_id).bind(2, to_string(g.arm));
      bind_pose(s, 3, g.pose);
      s.bind(11, g.attempts).bind(12, g.successes).bind(13, g.source_demonstration_id);
      if (Status st = s.run("add model grasp"); !st.ok()) {
        Error e = st.error();
        if (e.code == "not_found") e.message = "the model or source demonstration does not exist";
        return e;
      }
      return grasp_locked(db_.last_insert_id());
    });
  }

  Result<std::vector<ModelGrasp>> list_grasps(std::int64_t model_id) override {
    GL_LOCK(db_);
    static const std::string q = std::string(kGraspSelect) + " WHERE model_id = ? ORDER BY id";
    PG_PREPARE(s, db_, q.c_str());
    s.bind(1, model_id);
    std::vector<ModelGrasp> out;
    for (;;) {
      Result<bool> row = s.step("list model grasps");
      if (!row.ok()) return row.error();
      if (!*row) break;
      Result<ModelGrasp> g = read_grasp(s);
      if (!g.ok()) return g.error();
      out.push_back(std::move(*g));
    }
    return out;
  }

  Result<ModelGrasp> record_grasp_attempt(std::int64_t grasp_id, bool success) override {
    GL_LOCK(db_);
    return db_.write("record grasp attempt", [&]() -> Result<ModelGrasp> {
      PG_PREPARE(s, db_,
                 "UPDATE model_grasps SET attempts = attempts + 1, successes = successes + ? "
                 "WHERE id = ?");
      s.bind(1, success ? std::int64_t{1} : std::int64_t{0}).bind(2, grasp_id);
      GL_TRY(s.run("record grasp attempt"));
      GL_TRY(changed("model grasp", grasp_id));
      return grasp_locked(grasp_id);
    });
  }

  Status set_grasp_counts(std::int64_t grasp_id, std::int64_t attempts,
                          std::int64_t successes) override {
    GL_TRY(check_grasp_counts(attempts, successes));
    GL_LOCK(db_);
    return db_.write("set grasp counts", [&]() -> Status {
      PG_PREPARE(s, db_, "UPDATE model_grasps SET attempts = ?, successes = ? WHERE id = ?");
      s.bind(1, attempts).bind(2, successes).bind(3, grasp_id);
      GL_TRY(s.run("set grasp counts"));
      return changed("model grasp", grasp_id);
    });
  }

  Status set_grasp_pose(std::int64_t grasp_id, const Pose& pose) override {
    GL_TRY(check_pose("pose", pose));
    GL_LOCK(db_);
    return db_.write("set grasp pose", [&]() -> Status {
      PG_PREPARE(s, db_,
                 "UPDATE model_grasps SET pose_frame = ?, px = ?, py = ?, pz = ?, qw = ?, qx = ?, "
                 "qy = ?, qz = ? WHERE id = ?");
      bind_pose(s, 1, pose);
      s.bind(9, grasp_id);
      GL_TRY(s.run("set grasp pose"));
      return changed("model grasp", grasp_id);
    });
  }

  Status delete_grasp(std::int64_t grasp_id) override {
    GL_LOCK(db_);
    return db_.write("delete grasp", [&]() -> Status {
      PG_PREPARE(s, db_, "DELETE FROM model_grasps WHERE id = ?");
      s.bind(1, grasp_id);
      GL_TRY(s.run("delete grasp"));
      return changed("model grasp", grasp_id);
    });
  }

  Result<MergePair> add_merge_pair(const NewMergePair& p) override {
    GL_TRY(check_id("a.id", p.a.id));
    GL_TRY(check_id("b.id", p.b.id));
    GL_TRY(check_json("metrics_json", p.metrics_json, kMaxJson));
    if (p.b_to_a) GL_TRY(check_pose("b_to_a", *p.b_to_a));
    GL_LOCK(db_);
    return db_.write("add merge pair", [&]() -> Result<MergePair> {
      PG_PREPARE(s, db_,
                 "INSERT INTO merge_pairs(a_kind, a_demonstration_id, a_model_id, b_kind, "
                 "b_demonstration_id, b_model_id, metrics_json, label, source, created_at_ms, "
                 "updated_at_ms, b_to_a_frame, b_to_a_px, b_to_a_py, b_to_a_pz, b_to_a_qw, "
                 "b_to_a_qx, b_to_a_qy, b_to_a_qz) VALUES(?,?,?,?,?,?,?,?,?,?,?,?,?,?,?,?,?,?,?)");
      auto bind_ref = [&](int first, const CloudRef& r) {
        s.bind(first, to_string(r.kind));
        if (r.kind == CloudKind::demonstration) {
          s.bind(first + 1, r.id).bind_null(first + 2);
        } else {
          s.bind_null(first + 1).bind(first + 2, r.id);
        }
      };
      bind_ref(1, p.a);
      bind_ref(4, p.b);
      s.bind(7, p.metrics_json).bind(8, to_string(p.label)).bind(9, to_string(p.source));
      s.bind(10, p.created_at_ms).bind(11, p.created_at_ms);
      if (p.b_to_a) {
        bind_pose(s, 12, *p.b_to_a);
      } else {
        for (int c = 12; c < 20; ++c) s.bind_null(c);
      }
      if (Status st = s.run("add merge pair"); !st.ok()) {
        Error e = st.error();
        if (e.code == "not_found") e.message = "a referenced demonstration or model does not exist";
        return e;
      }
      return pair_locked(db_.last_insert_id());
    });
  }

  Result<MergePair> get_merge_pair(std::int64_t id) override {
    GL_LOCK(db_);
    return pair_locked(id);
  }

  Status set_merge_label(std::int64_t id, MergeLabel label, LabelSource source,
                         std::int64_t now_ms) override {
    GL_LOCK(db_);
    return db_.write("set merge label", [&]() -> Status {
      PG_PREPARE(s, db_,
                 "UPDATE merge_pairs SET label = ?, source = ?, updated_at_ms = ? WHERE id = ?");
      s.bind(1, to_string(label)).bind(2, to_string(source)).bind(3, now_ms).bind(4, id);
      GL_TRY(s.run("set merge label"));
      return changed("merge pair", id);
    });
  }

  Result<std::vector<MergePair>> list_merge_pairs(std::optional<MergeLabel> label,
                                                  std::int64_t after_id,
                                                  std::int64_t limit) override {
    GL_TRY(check_limit(limit));
    GL_LOCK(db_);
    static const std::string all = std::string(kPairSelect) + " WHERE id > ? ORDER BY id LIMIT ?";
    static const std::string by_label =
        std::string(kPairSelect) + " WHERE id > ? AND label = ? ORDER BY id LIMIT ?";
    PG_PREPARE(s, db_, label ? by_label.c_str() : all.c_str());
    s.bind(1, after_id);
    if (label) {
      s.bind(2, to_string(*label)).bind(3, limit);
    } else {
      s.bind(2, limit);
    }
    std::vector<MergePair> out;
    for (;;) {
      Result<bool> row = s.step("list merge pairs");
      if (!row.ok()) return row.error();
      if (!*row) break;
      Result<MergePair> p = read_pair(s);
      if (!p.ok()) return p.error();
      out.push_back(std::move(*p));
    }
    return out;
  }

 private:
  Status changed(const char* what, std::int64_t id) {
    if (db_.changes() == 0)
      return not_found(std::string(what) + " " + std::to_string(id) + " does not exist");
    return ok_status();
  }

  Result<ObjectModel> model_locked(std::int64_t id) {
    static const std::string q =
        std::string(kModelSummary) + ", cloud FROM object_models WHERE id = ?";
    PG_PREPARE(s, db_, q.c_str());
    s.bind(1, id);
    Result<bool> row = s.step("read object model");
    if (!row.ok()) return row.error();
    if (!*row) return not_found("object model " + std::to_string(id) + " does not exist");
    ObjectModel m;
    m.summary = read_model_summary(s);
    Result<PointCloud> cloud = decode_cloud_blob(s.blob(7));
    if (!cloud.ok()) return cloud.error();
    m.cloud = std::move(*cloud);
    return m;
  }

  Result<ModelGrasp> grasp_locked(std::int64_t id) {
    static const std::string q = std::string(kGraspSelect) + " WHERE id = ?";
    PG_PREPARE(s, db_, q.c_str());
    s.bind(1, id);
    Result<bool> row = s.step("read model grasp");
    if (!row.ok()) return row.error();
    if (!*row) return not_found("model grasp " + std::to_string(id) + " does not exist");
    return read_grasp(s);
  }

  Result<MergePair> pair_locked(std::int64_t id) {
    static const std::string q = std::string(kPairSelect) + " WHERE id = ?";
    PG_PREPARE(s, db_, q.c_str());
    s.bind(1, id);
    Result<bool> row = s.step("read merge pair");
    if (!row.ok()) return row.error();
    if (!*row) return not_found("merge pair " + std::to_string(id) + " does not exist");
    return read_pair(s);
  }

  Db& db_;
};

constexpr const char* kRunCols =
    "id, kind, parameters_json, status, created_at_ms, started_at_ms, finished_at_ms, report_text";

Result<LearningRun> read_run(const Stmt& s) {
  LearningRun r;
  r.id = s.i64(0);
  r.kind = s.text(1);
  r.parameters_json = s.text(2);
  Result<RunStatus> st = parse_run_status(s.text(3));
  if (!st.ok()) return make_error("corrupt", "stored run status is invalid");
  r.status = *st;
  r.created_at_ms = s.i64(4);
  r.started_at_ms = s.opt_i64(5);
  r.finished_at_ms = s.opt_i64(6);
  r.report_text = s.text(7);
  return r;
}

class PgRuns final : public LearningRunRepository {
 public:
  explicit PgRuns(Db& db) : db_(db) {}

  Result<LearningRun> create(const NewLearningRun& r) override {
    GL_TRY(check_token("kind", r.kind, kMaxEventType));
    GL_TRY(check_json("parameters_json", r.parameters_json, kMaxJson));
    GL_LOCK(db_);
    return db_.write("create learning run", [&]() -> Result<LearningRun> {
      PG_PREPARE(s, db_,
                 "INSERT INTO learning_runs(kind, parameters_json, status, created_at_ms) "
                 "VALUES(?,?,?,?)");
      s.bind(1, r.kind).bind(2, r.parameters_json).bind(3, to_string(r.status));
      s.bind(4, r.created_at_ms);
      GL_TRY(s.run("create learning run"));
      return get_locked(db_.last_insert_id());
    });
  }

  Result<LearningRun> get(std::int64_t id) override {
    GL_LOCK(db_);
    return get_locked(id);
  }

  Result<std::vector<LearningRun>> list(std::int64_t limit) override {
    GL_TRY(check_limit(limit));
    GL_LOCK(db_);
    static const std::string q =
        std::string("SELECT ") + kRunCols + " FROM learning_runs ORDER BY id DESC LIMIT ?";
    PG_PREPARE(s, db_, q.c_str());
    s.bind(1, limit);
    std::vector<LearningRun> out;
    for (;;) {
      Result<bool> row = s.step("list learning runs");
      if (!row.ok()) return row.error();
      if (!*row) break;
      Result<LearningRun> r = read_run(s);
      if (!r.ok()) return r.error();
      out.push_back(std::move(*r));
    }
    return out;
  }

  Status set_status(std::int64_t id, RunStatus status, std::int64_t now_ms) override {
    GL_LOCK(db_);
    return db_.write("set run status", [&]() -> Status {
      PG_PREPARE(s, db_,
                 "UPDATE learning_runs SET status = ?, started_at_ms = CASE WHEN ? = 'running' "
                 "AND started_at_ms IS NULL THEN ? ELSE started_at_ms END WHERE id = ?");
      s.bind(1, to_string(status)).bind(2, to_string(status)).bind(3, now_ms).bind(4, id);
      GL_TRY(s.run("set run status"));
      if (db_.changes() == 0)
        return not_found("learning run " + std::to_string(id) + " does not exist");
      return ok_status();
    });
  }

  Status finish(std::int64_t id, RunStatus status, std::int64_t finished_at_ms,
                const std::string& report_text,
                const std::vector<std::uint8_t>& report_blob) override {
    if (status == RunStatus::queued || status == RunStatus::running)
      return make_error("invalid_argument", "a run finishes as succeeded, failed or cancelled",
                        "status");
    GL_TRY(check_text("report_text", report_text, 0, kMaxReportText));
    if (report_blob.size() > kMaxReportBlob)
      return make_error("invalid_argument",
                        "report_blob must be at most " + std::to_string(kMaxReportBlob) + " bytes",
                        "report_blob");
    GL_LOCK(db_);
    return db_.write("finish learning run", [&]() -> Status {
      PG_PREPARE(s, db_,
                 "UPDATE learning_runs SET status = ?, finished_at_ms = ?, report_text = ?, "
                 "report_blob = ? WHERE id = ?");
      s.bind(1, to_string(status)).bind(2, finished_at_ms).bind(3, report_text);
      s.bind_blob(4, report_blob).bind(5, id);
      GL_TRY(s.run("finish learning run"));
      if (db_.changes() == 0)
        return not_found("learning run " + std::to_string(id) + " does not exist");
      return ok_status();
    });
  }

 private:
  Result<LearningRun> get_locked(std::int64_t id) {
    static const std::string q =
        std::string("SELECT ") + kRunCols + ", report_blob FROM learning_runs WHERE id = ?";
    PG_PREPARE(s, db_, q.c_str());
    s.bind(1, id);
    Result<bool> row = s.step("read learning run");
    if (!row.ok()) return row.error();
    if (!*row) return not_found("learning run " + std::to_string(id) + " does not exist");
    Result<LearningRun> r = read_run(s);
    if (!r.ok()) return r.error();
    r->report_blob = s.blob(8);
    return r;
  }

  Db& db_;
};

}  // namespace

std::unique_ptr<DemonstrationRepository> make_demonstration_repository(Db& db) {
  return std::make_unique<PgDemonstrations>(db);
}
std::unique_ptr<ModelRepository> make_model_repository(Db& db) {
  return std::make_unique<PgModels>(db);
}
std::unique_ptr<LearningRunRepository> make_learning_run_repository(Db& db) {
  return std::make_unique<PgRuns>(db);
}

}  // namespace grasplab::storage::detail::pg
