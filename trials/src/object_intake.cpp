// Object intake for the library: files -> importer -> properties and
// previews (object_intake.hpp).
#include "grasplab/trials/object_intake.hpp"

#include <fcntl.h>
#include <png.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <limits>

#include "grasplab/core/eigen.hpp"
#include "grasplab/sim/camera.hpp"
#include "grasplab/sim/mesh_import.hpp"
#include "grasplab/sim/object_catalog.hpp"
#include "grasplab/sim/renderer.hpp"
#include "grasplab/sim/table.hpp"
#include "grasplab/storage/object_archive.hpp"
#include "grasplab/storage/store.hpp"
#include "grasplab/trials/object_sets.hpp"
#include "private_files.hpp"

namespace grasplab::trials {
namespace {

namespace fs = std::filesystem;

Result<sim::ObjectSpec> import_in(const TempDir& dir, const std::vector<storage::ObjectFile>& files,
                                  const std::string& description_file) {
  if (Status st = materialise(dir.path(), files); !st.ok()) return st.error();
  Result<sim::ObjectSpec> spec = sim::load_object_description(dir.path() / description_file);
  if (!spec.ok()) {
    Error e = spec.error();
    e.message = strip_dir(e.message, dir.path());
    e.field = strip_dir(e.field, dir.path());
    return e;
  }
  return spec;
}

std::string find_description(const std::vector<storage::ObjectFile>& files) {
  std::string found;
  int count = 0;
  for (const storage::ObjectFile& f : files) {
    const bool top = f.path.find('/') == std::string::npos;
    if (top && f.path.size() > 5 && f.path.ends_with(".json")) {
      found = f.path;
      ++count;
    }
  }
  return count == 1 ? found : (count == 0 ? "" : "*");
}

void write_png_cb(png_structp png, png_bytep data, png_size_t n) {
  auto* out = static_cast<std::vector<std::uint8_t>*>(png_get_io_ptr(png));
  out->insert(out->end(), data, data + n);
}

Result<std::vector<std::uint8_t>> encode_png_rgb(const std::vector<std::uint8_t>& rgb, int w,
                                                 int h) {
  png_structp png = png_create_write_struct(PNG_LIBPNG_VER_STRING, nullptr, nullptr, nullptr);
  if (!png) return make_error("io_error", "cannot start the PNG encoder");
  png_infop info = png_create_info_struct(png);
  std::vector<std::uint8_t> out;
  if (!info || setjmp(png_jmpbuf(png))) {
    png_destroy_write_struct(&png, info ? &info : nullptr);
    return make_error("io_error", "PNG encoding failed");
  }
  png_set_write_fn(png, &out, write_png_cb, nullptr);
  png_set_IHDR(png, info, static_cast<png_uint_32>(w), static_cast<png_uint_32>(h), 8,
               PNG_COLOR_TYPE_RGB, PNG_INTERLACE_NONE, PNG_COMPRESSION_TYPE_DEFAULT,
               PNG_FILTER_TYPE_DEFAULT);
  png_write_info(png, info);
  for (int y = 0; y < h; ++y)
    png_write_row(png, const_cast<png_bytep>(rgb.data() + static_cast<std::size_t>(y) * w * 3));
  png_write_end(png, nullptr);
  png_destroy_write_struct(&png, &info);
  return out;
}

// A turntable: `views` cameras around the object at 30 degrees elevation,
// looking at the centre of its bounding box, far enough to see all of it.
Result<std::vector<std::vector<std::uint8_t>>> render_previews(const sim::ObjectSpec& spec,
                                                               int views, int size) {
  std::vector<std::vector<std::uint8_t>> out;
  if (views <= 0) return out;
  Result<std::unique_ptr<sim::Renderer>> r = sim::Renderer::create(size, size);
  if (!r.ok()) return r.error();
  std::vector<sim::DrawItem> items;
  Eigen::Vector3d lo = Eigen::Vector3d::Constant(std::numeric_limits<double>::max());
  Eigen::Vector3d hi = -lo;
  for (const sim::PartSpec& part : spec.parts) {
    const int id = (*r)->add_mesh(part.visual);
    if (id < 0) continue;
    sim::DrawItem item;
    item.mesh_id = id;
    item.world_from_mesh = to_isometry(part.pose_in_object);
    item.label = 1;
    items.push_back(item);
    for (std::size_t v = 0; v < part.visual.vertex_count(); ++v) {
      const Eigen::Vector3d p =
          item.world_from_mesh * Eigen::Vector3d(part.visual.positions[3 * v],
                                                 part.visual.positions[3 * v + 1],
                                                 part.visual.positions[3 * v + 2]);
      lo = lo.cwiseMin(p);
      hi = hi.cwiseMax(p);
    }
  }
  if (items.empty())
    return make_error("invalid_argument", "the object has no visual mesh", "visual");
  const Eigen::Vector3d centre = 0.5 * (lo + hi);
  const double radius = std::max(0.5 * (hi - lo).norm(), 1e-3);
  const double fov = 0.7;  // radians, both axes
  const double dist = radius / std::sin(fov / 2) * 1.1;
  sim::RenderRequest req;
  req.intrinsics =
      sim::CameraIntrinsics::from_fov(size, size, fov, fov, dist * 0.05, dist * 3 + radius);
  req.want_depth = false;
  sim::RenderedView view;
  for (int i = 0; i < views; ++i) {
    const double yaw = 2 * M_PI * i / views + M_PI / 4;
    const double elev = M_PI / 6;
    const Eigen::Vector3d eye =
        centre + dist * Eigen::Vector3d(std::cos(elev) * std::cos(yaw),
                                        std::cos(elev) * std::sin(yaw), std::sin(elev));
    req.world_from_camera = sim::look_at(eye, centre);
    if (Status st = (*r)->render(req, items, view); !st.ok()) return st.error();
    Result<std::vector<std::uint8_t>> png = encode_png_rgb(view.rgb, view.width, view.height);
    if (!png.ok()) return png.error();
    out.push_back(std::move(*png));
  }
  return out;
}

}  // namespace

Vec3 visual_extent(const sim::ObjectSpec& spec) {
  Eigen::Vector3d lo = Eigen::Vector3d::Constant(std::numeric_limits<double>::max());
  Eigen::Vector3d hi = -lo;
  bool any = false;
  for (const sim::PartSpec& part : spec.parts) {
    const Eigen::Isometry3d t = to_isometry(part.pose_in_object);
    for (std::size_t v = 0; v < part.visual.vertex_count(); ++v) {
      const Eigen::Vector3d p =
          t * Eigen::Vector3d(part.visual.positions[3 * v], part.visual.positions[3 * v + 1],
                              part.visual.positions[3 * v + 2]);
      lo = lo.cwiseMin(p);
      hi = hi.cwiseMax(p);
      any = true;
    }
  }
  if (!any) return {0, 0, 0};
  return {hi.x() - lo.x(), hi.y() - lo.y(), hi.z() - lo.z()};
}

std::vector<std::string> scene_problems(const sim::ObjectSpec& spec) {
  std::vector<std::string> out;
  const Vec3 e = visual_extent(spec);
  const sim::TableGeometry table;
  Eigen::Vector2d smin, smax;
  table.section_bounds(0, smin, smax);
  const double sx = smax.x() - smin.x(), sy = smax.y() - smin.y();
  auto cm = [](double m) { return std::to_string(static_cast<int>(std::lround(m * 100))); };
  if (std::max(e.x, e.y) > std::max(sx, sy) || std::min(e.x, e.y) > std::min(sx, sy))
    out.push_back("too big for the table: its footprint is " + cm(e.x) + " x " + cm(e.y) +
                  " cm, a table section is " + cm(sx) + " x " + cm(sy) + " cm");
  if (e.z > 0.5) out.push_back("too tall for the table scene: " + cm(e.z) + " cm (at most 50 cm)");
  if (std::optional<std::string> why = why_gripper_cannot_hold(spec))
    out.push_back("the gripper cannot hold it: " + *why);
  return out;
}

Result<sim::ObjectSpec> load_library_object(const std::vector<storage::ObjectFile>& files,
                                            const std::string& description_file) {
  TempDir dir;
  return import_in(dir, files, description_file);
}

Result<IntakeResult> intake_object(const std::vector<storage::ObjectFile>& files,
                                   const IntakeOptions& options) {
  if (files.empty()) return make_error("invalid_argument", "the upload holds no files", "archive");
  if (files.size() > storage::kMaxObjectFiles)
    return make_error(
        "invalid_argument",
        "an object has at most " + std::to_string(storage::kMaxObjectFiles) + " files", "archive");
  if (options.preview_views < 0 ||
      options.preview_views > static_cast<int>(storage::kMaxObjectPreviews))
    return make_error("invalid_argument", "preview_views must be 0..8", "preview_views");
  if (options.preview_size < 32 || options.preview_size > 1024)
    return make_error("invalid_argument", "preview_size must be 32..1024", "preview_size");
  std::string desc = options.description_file;
  if (desc.empty()) {
    desc = find_description(files);
    if (desc.empty())
      return make_error("invalid_argument",
                        "the upload has no object description: put one .json file (see "
                        "docs/object-description.md) at the top level",
                        "archive");
    if (desc == "*")
      return make_error("invalid_argument",
                        "the upload has several .json files at the top level; name the "
                        "description",
                        "archive");
  }
  const auto it = std::find_if(files.begin(), files.end(),
                               [&](const storage::ObjectFile& f) { return f.path == desc; });
  if (it == files.end())
    return make_error("invalid_argument", "the description " + desc + " is not in the upload",
                      "description_file");

  TempDir dir;
  Result<sim::ObjectSpec> spec = import_in(dir, files, desc);
  if (!spec.ok()) return spec.error();

  IntakeResult out;
  storage::NewLibraryObject& o = out.object;
  o.name = spec->name;
  for (char c : o.name) {
    const bool ok =
        (c >= 'a' && c <= 'z') || (c >= '0' && c <= '9') || c == '_' || c == '.' || c == '-';
    if (!ok || o.name.size() > storage::kMaxObjectName)
      return make_error(
          "invalid_argument",
          desc + ": name '" + o.name + "' must be 1..64 characters of [a-z0-9_.-] for the library",
          "name");
  }
  if (o.name.empty()) return make_error("invalid_argument", desc + ": name is empty", "name");
  o.description_file = desc;
  o.description_json.assign(it->bytes.begin(), it->bytes.end());
  o.files = files;
  o.extent_m = visual_extent(*spec);
  o.mass_kg = 0;
  o.hull_count = 0;
  for (const sim::PartSpec& p : spec->parts) {
    o.mass_kg += p.mass;
    o.hull_count += static_cast<std::int64_t>(p.shapes.size());
  }
  Result<std::vector<std::vector<std::uint8_t>>> previews =
      render_previews(*spec, options.preview_views, options.preview_size);
  if (!previews.ok()) return previews.error();
  o.previews = std::move(*previews);
  out.problems = scene_problems(*spec);
  out.spec = std::move(*spec);
  return out;
}

namespace {

Result<sim::ObjectSpec> builtin_object(const std::string& name) {
  if (Result<sim::ObjectSpec> g = sim::generated_object(name); g.ok()) return g;
  return object_by_name(name);
}

// Catalog names separated by commas (no empty name).
std::optional<std::vector<std::string>> split_names(const std::string& set) {
  std::vector<std::string> out;
  std::size_t start = 0;
  while (start <= set.size()) {
    const std::size_t comma = std::min(set.find(',', start), set.size());
    out.push_back(set.substr(start, comma - start));
    if (out.back().empty()) return std::nullopt;
    start = comma + 1;
  }
  return out;
}

std::optional<std::vector<sim::ObjectSpec>> builtin_set(const std::string& set) {
  if (set.empty() || set == "default" || set == "paper10") return sim::default_objects();
  if (set == "property") return sim::property_objects();
  if (set == "all") return sim::all_generated_objects();
  return std::nullopt;
}

}  // namespace

bool is_builtin_object_set(const std::string& object_set) {
  if (builtin_set(object_set)) return true;
  std::optional<std::vector<std::string>> names = split_names(object_set);
  if (!names || names->size() < 2) {
    // one name: a catalog object, or else (maybe) a library set
    return names && builtin_object((*names)[0]).ok();
  }
  return true;  // a comma list is never a library set name (resolve checks its names)
}

Status check_object_set_name(const std::string& name) {
  if (name.find(',') != std::string::npos)
    return make_error("invalid_argument", "object set name '" + name + "' has a ','", "name");
  if (builtin_set(name) || builtin_object(name).ok())
    return make_error("invalid_argument",
                      "object set name '" + name +
                          "' is taken by a built-in set or catalog object; choose another",
                      "name");
  return ok_status();
}

std::vector<std::string> builtin_object_names() {
  std::vector<std::string> out;
  for (const sim::ObjectSpec& s : sim::all_generated_objects()) out.push_back(s.name);
  for (const sim::ObjectSpec& s : twenty_nine_objects())
    if (std::find(out.begin(), out.end(), s.name) == out.end()) out.push_back(s.name);
  return out;
}

Result<ResolvedObjectSet> resolve_object_set(storage::Store& db, const std::string& object_set) {
  ResolvedObjectSet out;
  auto add = [&](sim::ObjectSpec spec, const std::string& what) -> Status {
    for (const sim::ObjectSpec& o : out.objects)
      if (o.name == spec.name)
        return make_error(
            "invalid_argument",
            "object set '" + object_set + "': two objects named '" + spec.name + "' (" + what + ")",
            "object_set");
    for (const std::string& p : scene_problems(spec)) out.problems.push_back(spec.name + ": " + p);
    out.objects.push_back(std::move(spec));
    return ok_status();
  };
  if (std::optional<std::vector<sim::ObjectSpec>> b = builtin_set(object_set)) {
    for (sim::ObjectSpec& s : *b)
      if (Status st = add(std::move(s), "built in"); !st.ok()) return st.error();
    return out;
  }
  if (object_set.find(',') == std::string::npos || !is_builtin_object_set(object_set)) {
    Result<storage::ObjectSet> set = db.objects().find_set(object_set);
    if (set.ok()) {
      out.varied_poses = set->varied_poses;
      for (const storage::ObjectSetMember& m : set->members) {
        if (m.builtin) {
          Result<sim::ObjectSpec> spec = builtin_object(*m.builtin);
          if (!spec.ok())
            return make_error(
                "invalid_argument",
                "object set '" + object_set + "': unknown built-in object '" + *m.builtin + "'",
                "object_set");
          if (Status st = add(std::move(*spec), "built in"); !st.ok()) return st.error();
          continue;
        }
        const std::int64_t id = m.object_id.value_or(0);
        Result<storage::LibraryObject> rec = db.objects().get_object(id);
        if (!rec.ok()) return rec.error();
        Result<std::vector<storage::ObjectFile>> files = db.objects().object_files(id);
        if (!files.ok()) return files.error();
        Result<sim::ObjectSpec> spec = load_library_object(*files, rec->description_file);
        if (!spec.ok()) {
          Error e = spec.error();
          e.message = "object set '" + object_set + "', library object '" + rec->name + "' v" +
                      std::to_string(rec->version) + ": " + e.message;
          return e;
        }
        spec->name = rec->name;
        if (Status st = add(std::move(*spec), "library v" + std::to_string(rec->version)); !st.ok())
          return st.error();
      }
      return out;
    }
    if (set.error().code != "not_found") return set.error();
  }
  std::optional<std::vector<std::string>> names = split_names(object_set);
  if (!names)
    return make_error("invalid_argument",
                      "object set '" + object_set + "': an empty name in the list", "object_set");
  for (const std::string& n : *names) {
    Result<sim::ObjectSpec> spec = builtin_object(n);
    if (!spec.ok())
      return make_error("invalid_argument",
                        "object set '" + object_set + "': unknown object or set '" + n +
                            "' (use default, property, all, catalog names or a library "
                            "object set)",
                        "object_set");
    if (Status st = add(std::move(*spec), "built in"); !st.ok()) return st.error();
  }
  return out;
}

}  // namespace grasplab::trials
