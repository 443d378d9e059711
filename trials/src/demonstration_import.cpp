// Demonstrations recorded elsewhere into a study (demonstration_import.hpp).
#include "grasplab/trials/demonstration_import.hpp"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <optional>

#include "grasplab/core/eigen.hpp"
#include "grasplab/core/pcd.hpp"
#include "grasplab/learning/registration.hpp"
#include "grasplab/storage/store.hpp"
#include "private_files.hpp"

namespace grasplab::trials {

namespace fs = std::filesystem;
using Json = nlohmann::json;

Result<std::string> read_file_bounded(const std::string& path, std::size_t max_bytes) {
  std::error_code ec;
  if (!fs::is_regular_file(path, ec))
    return make_error("not_found", "no such file '" + path + "'", path);
  const auto size = fs::file_size(path, ec);
  if (ec) return make_error("io_error", "cannot read '" + path + "': " + ec.message(), path);
  if (size > max_bytes)
    return make_error("out_of_range",
                      "'" + path + "' is larger than " + std::to_string(max_bytes >> 20) + " MiB",
                      path);
  std::ifstream f(path, std::ios::binary);
  std::string data(static_cast<std::size_t>(size), '\0');
  if (!f || !f.read(data.data(), static_cast<std::streamsize>(size)))
    return make_error("io_error", "cannot read '" + path + "'", path);
  return data;
}

Result<LoadedPcd> load_pcd_file(const std::string& path) {
  auto data = read_file_bounded(path, kMaxImportPcdBytes);
  if (!data) return data.error();
  LoadedPcd out;
  auto cloud = decode_pcd(*data, &out.labels);
  if (!cloud) {
    Error e = cloud.error();
    e.message = path + ": " + e.message;
    e.field = path;
    return e;
  }
  out.cloud = std::move(cloud.value());
  if (out.labels.size() != out.cloud.size()) out.labels.clear();
  return out;
}

std::size_t distinct_labels(const LoadedPcd& l) {
  std::vector<std::uint32_t> v = l.labels;
  std::sort(v.begin(), v.end());
  return static_cast<std::size_t>(std::unique(v.begin(), v.end()) - v.begin());
}

Result<std::vector<std::string>> pcd_files(const std::string& dir, std::size_t limit) {
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) return make_error("not_found", "no directory '" + dir + "'", dir);
  std::vector<std::string> out;
  for (fs::directory_iterator it(dir, ec), end; !ec && it != end; it.increment(ec)) {
    if (!it->is_regular_file(ec) || it->path().extension() != ".pcd") continue;
    if (out.size() >= limit)
      return make_error("out_of_range",
                        "'" + dir + "' has more than " + std::to_string(limit) + " PCD files", dir);
    out.push_back(it->path().string());
  }
  if (ec) return make_error("io_error", "cannot list '" + dir + "': " + ec.message(), dir);
  std::sort(out.begin(), out.end());
  return out;
}

namespace {

// Parses {position {x,y,z}, orientation {w,x,y,z}} (metres; a non-zero
// quaternion, normalised here). Errors name `field`.
Result<Eigen::Isometry3d> parse_pose(const Json& j, const std::string& field) {
  auto bad = [&](const std::string& why) {
    return make_error("invalid_argument", field + ": " + why, field);
  };
  if (!j.is_object()) return bad("must be an object {position {x,y,z}, orientation {w,x,y,z}}");
  for (const auto& [k, v] : j.items())
    if (k != "position" && k != "orientation" && k != "frame" && k != "matrix")
      return bad("unknown key '" + k + "'");
  if (!j.contains("position") || !j["position"].is_object()) return bad("position {x,y,z} missing");
  if (!j.contains("orientation") || !j["orientation"].is_object())
    return bad("orientation {w,x,y,z} missing");
  double v[7];
  const char* keys[7] = {"x", "y", "z", "w", "x", "y", "z"};
  for (int i = 0; i < 7; ++i) {
    const Json& o = i < 3 ? j["position"] : j["orientation"];
    const std::string sub = i < 3 ? "position." : "orientation.";
    if (!o.contains(keys[i]) || !o[keys[i]].is_number())
      return bad(sub + keys[i] + " must be a number");
    v[i] = o[keys[i]].get<double>();
    if (!std::isfinite(v[i])) return bad(sub + keys[i] + " is not finite");
    if (i < 3 && std::abs(v[i]) > 100) return bad(sub + keys[i] + " is beyond 100 m");
  }
  Eigen::Quaterniond q(v[3], v[4], v[5], v[6]);
  if (q.norm() < 1e-6) return bad("orientation is a zero quaternion");
  Eigen::Isometry3d t = Eigen::Isometry3d::Identity();
  t.linear() = q.normalized().toRotationMatrix();
  t.translation() = Eigen::Vector3d(v[0], v[1], v[2]);
  return t;
}

constexpr std::size_t kMaxImageFileBytes = 8u * 1024 * 1024;
constexpr std::size_t kMaxSideJsonBytes = 1024 * 1024;

// One checked demonstration of an import folder.
struct Candidate {
  std::string pcd;
  storage::NewDemonstration demo;
};

// A name inside the import folder: relative, no "..", no absolute path.
bool safe_relative(const std::string& s) {
  if (s.empty() || s.size() > 255 || s[0] == '/' || s.find('\\') != std::string::npos) return false;
  for (const auto& part : fs::path(s))
    if (part == "..") return false;
  return true;
}

Result<storage::PressureArray> parse_pressure(const Json& j, int rows, int cols,
                                              const std::string& field) {
  storage::PressureArray a;
  a.rows = static_cast<std::uint16_t>(rows);
  a.cols = static_cast<std::uint16_t>(cols);
  if (!j.is_array() || j.size() != static_cast<std::size_t>(rows * cols))
    return make_error("invalid_argument",
                      field + " must be an array of rows x cols = " + std::to_string(rows * cols) +
                          " numbers (newtons, row-major)",
                      field);
  for (const Json& v : j) {
    if (!v.is_number() || !std::isfinite(v.get<double>()) || v.get<double>() < 0 ||
        v.get<double>() > 1e4)
      return make_error("invalid_argument", field + " values must be numbers in 0 .. 10000 N",
                        field);
    a.values.push_back(v.get<float>());
  }
  return a;
}

// Checks one PCD + JSON pair and builds its demonstration (cloud and
// gripper pose in base_link). Errors name the file and the field.
Result<Candidate> check_demonstration(const std::string& pcd_path) {
  Candidate c;
  c.pcd = pcd_path;
  const fs::path json_path = fs::path(pcd_path).replace_extension(".json");
  auto bad = [&](const std::string& why, const std::string& field = {}) {
    return make_error(
        "invalid_argument",
        json_path.filename().string() + (field.empty() ? "" : ": " + field) + ": " + why, field);
  };
  auto l = load_pcd_file(pcd_path);
  if (!l) return l.error();
  if (!l->labels.empty() && distinct_labels(*l) > 1)
    return make_error("invalid_argument",
                      pcd_path + ": " + std::to_string(distinct_labels(*l)) +
                          " clusters (field 'label'); one segmented object per file");
  if (l->cloud.empty()) return make_error("invalid_argument", pcd_path + ": no valid points");
  std::error_code ec;
  if (!fs::is_regular_file(json_path, ec))
    return make_error("not_found", pcd_path + ": no " + json_path.filename().string() +
                                       " beside it (label and gripper pose)");
  auto text = read_file_bounded(json_path.string(), kMaxSideJsonBytes);
  if (!text) return text.error();
  const Json j = Json::parse(*text, nullptr, false);
  if (j.is_discarded()) return bad("not valid JSON");
  if (!j.is_object()) return bad("must be a JSON object");
  static const std::vector<std::string> kKeys = {
      "label",        "frame", "frame_to_base_link", "gripper_pose",
      "arm",          "image", "finger_pressures",   "time_ms",
      "ground_truth", "note"};
  for (const auto& [k, v] : j.items())
    if (std::find(kKeys.begin(), kKeys.end(), k) == kKeys.end())
      return bad("unknown key (see docs/import.md)", k);
  // label
  if (!j.contains("label") || !j["label"].is_string()) return bad("required string", "label");
  const std::string label = j["label"].get<std::string>();
  if (label.empty() || label.size() > storage::kMaxLabel)
    return bad("1 .. " + std::to_string(storage::kMaxLabel) + " bytes", "label");
  for (unsigned char ch : label)
    if (ch < 0x20 || ch == 0x7f) return bad("control characters are not allowed", "label");
  if (label == "unknown") return bad("'unknown' is the recogniser's answer, not a label", "label");
  c.demo.label = label;
  // frame of the cloud and the gripper pose
  std::string frame = kBaseFrame;
  if (j.contains("frame")) {
    if (!j["frame"].is_string() || j["frame"].get<std::string>().empty() ||
        j["frame"].get<std::string>().size() > storage::kMaxFrameName)
      return bad("a frame name, 1 .. 64 bytes", "frame");
    frame = j["frame"].get<std::string>();
  }
  if (l->cloud.frame != kBaseFrame && l->cloud.frame != frame)
    return bad("the PCD says frame '" + l->cloud.frame + "' (its '# frame' comment), the JSON '" +
                   frame + "'",
               "frame");
  Eigen::Isometry3d to_base = Eigen::Isometry3d::Identity();
  if (frame != kBaseFrame) {
    if (!j.contains("frame_to_base_link"))
      return bad("required when frame is not base_link: the pose of frame '" + frame +
                     "' in base_link (z up)",
                 "frame_to_base_link");
    auto t = parse_pose(j["frame_to_base_link"], "frame_to_base_link");
    if (!t) return bad(t.error().message);
    to_base = *t;
  } else if (j.contains("frame_to_base_link")) {
    return bad("only with a frame other than base_link", "frame_to_base_link");
  }
  // gripper pose
  if (!j.contains("gripper_pose")) return bad("required", "gripper_pose");
  auto g = parse_pose(j["gripper_pose"], "gripper_pose");
  if (!g) return bad(g.error().message);
  c.demo.gripper_pose = to_pose(to_base * *g);
  if (j.contains("arm")) {
    if (!j["arm"].is_string()) return bad("left or right", "arm");
    auto arm = storage::parse_arm(j["arm"].get<std::string>(), "arm");
    if (!arm) return bad("left or right", "arm");
    c.demo.arm = *arm;
  }
  if (j.contains("time_ms")) {
    if (!j["time_ms"].is_number_integer() || j["time_ms"].get<std::int64_t>() < 0)
      return bad("milliseconds since the Unix epoch (a whole number >= 0)", "time_ms");
    c.demo.time_ms = j["time_ms"].get<std::int64_t>();
  }
  if (j.contains("note") && !j["note"].is_string()) return bad("a string", "note");
  // finger pressures
  if (j.contains("finger_pressures")) {
    const Json& f = j["finger_pressures"];
    if (!f.is_object()) return bad("an object {rows, cols, left, right}", "finger_pressures");
    for (const auto& [k, v] : f.items())
      if (k != "rows" && k != "cols" && k != "left" && k != "right")
        return bad("unknown key '" + k + "'", "finger_pressures");
    auto dim = [&](const char* k, int& out) {
      if (!f.contains(k) || !f[k].is_number_integer()) return false;
      out = f[k].get<int>();
      return out >= 1 && out <= static_cast<int>(storage::kMaxPressureDim);
    };
    int rows = 0, cols = 0;
    if (!dim("rows", rows) || !dim("cols", cols))
      return bad("rows and cols must be whole numbers 1 .. 64", "finger_pressures");
    for (const char* side : {"left", "right"}) {
      if (!f.contains(side)) continue;
      auto p = parse_pressure(f[side], rows, cols, std::string("finger_pressures.") + side);
      if (!p) return bad(p.error().message);
      (std::string(side) == "left" ? c.demo.left_finger : c.demo.right_finger) = std::move(*p);
    }
  }
  // head image
  if (j.contains("image")) {
    if (!j["image"].is_string() || !safe_relative(j["image"].get<std::string>()))
      return bad("a file name relative to the folder (no '..', no absolute path)", "image");
    const fs::path img = fs::path(pcd_path).parent_path() / j["image"].get<std::string>();
    auto data = read_file_bounded(img.string(), kMaxImageFileBytes);
    if (!data) return bad(data.error().message, "image");
    if (data->size() < 4 || static_cast<unsigned char>((*data)[0]) != 0xFF ||
        static_cast<unsigned char>((*data)[1]) != 0xD8 ||
        static_cast<unsigned char>((*data)[2]) != 0xFF)
      return bad(img.filename().string() + " is not a JPEG file", "image");
    c.demo.head_image_jpeg.assign(data->begin(), data->end());
  }
  // optional ground truth (a recorded object pose, e.g. from markers)
  if (j.contains("ground_truth")) {
    const Json& t = j["ground_truth"];
    if (!t.is_object() || !t.contains("object") || !t["object"].is_string() ||
        t["object"].get<std::string>().empty() ||
        t["object"].get<std::string>().size() > storage::kMaxName || !t.contains("pose"))
      return bad("{object: name, pose: {position, orientation}}", "ground_truth");
    auto p = parse_pose(t["pose"], "ground_truth.pose");
    if (!p) return bad(p.error().message);
    const std::string name = t["object"].get<std::string>();
    c.demo.ground_truth = storage::GroundTruth{name + "_1", name, to_pose(to_base * *p)};
  }
  // the cloud in base_link
  PointCloud cloud =
      frame == kBaseFrame ? std::move(l->cloud) : learning::transform_cloud(l->cloud, to_base);
  cloud.frame = kBaseFrame;
  if (Status s = learning::validate_cloud(cloud, kMaxCloudPoints, pcd_path); !s) return s.error();
  // the learning core must be able to use it (what build-models would skip)
  auto prepared = learning::prepare_cloud(cloud);
  if (!prepared)
    return make_error(prepared.error().code, pcd_path + ": " + prepared.error().message +
                                                 " (the learning core could not use it)");
  c.demo.cloud = std::move(cloud);
  return c;
}

Result<std::int64_t> ensure_row_user(storage::Store& store, std::int64_t now) {
  if (auto u = store.users().find_by_username("importer")) return u->id;
  storage::NewUser u;
  u.username = "importer";
  u.created_at_ms = now;
  auto created = store.users().create(u);
  if (!created) return created.error();
  return created->id;
}

}  // namespace

Result<ImportReport> import_demonstrations(storage::Store* store_ptr, const std::string& dir,
                                           const ImportOptions& o) {
  if (o.study.empty() || o.study.size() > storage::kMaxName)
    return make_error(
        "invalid_argument",
        "the study is an id or a name of 1 .. " + std::to_string(storage::kMaxName) + " bytes",
        "study");
  if (o.max_files < 1 || o.max_files > 100000)
    return make_error("invalid_argument", "max_files must be 1 .. 100000", "max_files");
  ImportReport rep;
  auto files = pcd_files(dir, o.max_files);
  if (!files) return files.error();
  if (files->empty())
    return make_error("invalid_argument", "no .pcd files in '" + dir + "'", "dir");
  rep.files = files->size();
  // check everything before the database is touched
  std::vector<Candidate> good;
  for (const std::string& f : *files) {
    auto c = check_demonstration(f);
    if (c)
      good.push_back(std::move(c.value()));
    else
      rep.rejected.emplace_back(fs::path(f).filename().string(), c.error().message);
  }
  // JSON files without their PCD: a demonstration that would silently be missing
  std::error_code ec;
  for (fs::directory_iterator it(dir, ec), end; !ec && it != end; it.increment(ec)) {
    if (it->path().extension() != ".json") continue;
    fs::path pcd = it->path();
    pcd.replace_extension(".pcd");
    if (!fs::exists(pcd, ec))
      rep.rejected.emplace_back(it->path().filename().string(),
                                "no " + pcd.filename().string() + " beside it");
  }
  rep.would_import = good.size();
  if (o.dry_run || good.empty() || (!rep.rejected.empty() && !o.skip_bad)) return rep;
  if (!store_ptr) return make_error("invalid_argument", "no database to import into", "db");
  storage::Store& store = *store_ptr;
  const std::int64_t now = o.now_ms;
  Status st = store.transaction([&]() -> Status {
    // the study: by id (must exist) or by name (created when missing)
    const std::string& s = o.study;
    const bool numeric =
        std::all_of(s.begin(), s.end(), [](char ch) { return ch >= '0' && ch <= '9'; });
    if (numeric && s.size() < 16) {
      auto st = store.studies().get_study(std::stoll(s));
      if (!st) return make_error("not_found", "no study with id " + s, "study");
      rep.study_id = st->id;
      rep.study_name = st->name;
    } else {
      auto studies = store.studies().list_studies();
      if (!studies) return studies.error();
      for (const storage::Study& x : *studies)
        if (x.name == s) rep.study_id = x.id, rep.study_name = x.name;
      if (rep.study_id == 0) {
        storage::NewStudy ns;
        ns.name = s;
        ns.description = "Demonstrations imported from " +
                         (o.source.empty() ? std::string("recorded data") : o.source);
        ns.created_at_ms = now;
        auto created = store.studies().create_study(ns);
        if (!created) return created.error();
        rep.study_id = created->id;
        rep.study_name = s;
      }
    }
    std::int64_t condition_id = 0;
    auto conditions = store.studies().list_conditions(rep.study_id);
    if (!conditions) return conditions.error();
    for (const storage::Condition& c : *conditions)
      if (c.name == "imported") condition_id = c.id;
    if (condition_id == 0) {
      auto created = store.studies().create_condition(
          {rep.study_id, "imported", storage::FeedbackLevel::none, "default"});
      if (!created) return created.error();
      condition_id = created->id;
    }
    std::int64_t env_id = 0;
    auto envs = store.environments().list();
    if (!envs) return envs.error();
    for (const storage::Environment& e : *envs)
      if (e.name == "imported data") env_id = e.id;
    if (env_id == 0) {
      auto created = store.environments().create({"imported data", "imported", 0, now});
      if (!created) return created.error();
      env_id = created->id;
    }
    auto user = ensure_row_user(store, now);
    if (!user) return user.error();
    storage::NewParticipantSession ns;
    ns.user_id = *user;
    ns.study_id = rep.study_id;
    ns.condition_id = condition_id;
    ns.environment_id = env_id;
    ns.started_at_ms = now;
    auto session = store.sessions().start(ns);
    if (!session) return session.error();
    std::int64_t k = 0;
    for (Candidate& c : good) {
      c.demo.session_id = session->id;
      if (c.demo.time_ms == 0) c.demo.time_ms = now + k;
      ++k;
      auto id = store.demonstrations().add(c.demo);
      if (!id) {
        Error e = id.error();
        e.message = c.pcd + ": " + e.message;
        return e;
      }
      ++rep.per_label[*c.demo.label];
    }
    return store.sessions().end(session->id, now + k, storage::SessionStatus::completed,
                                std::nullopt);
  });
  if (!st) return st.error();
  rep.imported = good.size();
  rep.stored = true;
  return rep;
}

Result<ImportReport> import_demonstration_files(storage::Store* store,
                                                const std::vector<storage::ObjectFile>& files,
                                                const ImportOptions& options) {
  TempDir dir("grasplab_import_");
  if (Status st = materialise(dir.path(), files); !st.ok()) return st.error();
  Result<ImportReport> r = import_demonstrations(store, dir.path().string(), options);
  if (!r) {
    Error e = r.error();
    e.message = strip_dir(e.message, dir.path());
    e.field = strip_dir(e.field, dir.path());
    return e;
  }
  for (auto& [file, why] : r->rejected) why = strip_dir(why, dir.path());
  return r;
}

}  // namespace grasplab::trials
