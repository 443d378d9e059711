// `grasplab objects ...`: the object library of a database, for scripts.
//   grasplab objects add --db lab.db mug.zip | mug.tar.gz | mug/ | mug/mug.json
//   grasplab objects list --db lab.db [--json]
//   grasplab objects show --db lab.db ID|NAME[@VERSION] [--json] [--previews DIR]
//   grasplab objects remove --db lab.db ID|NAME@VERSION
//   grasplab objects set-add --db lab.db SET MEMBER...   (catalog name, NAME[@VERSION], #ID)
//   grasplab objects sets --db lab.db [--json]
//   grasplab objects set-remove --db lab.db SET
// Exit codes: 0 ok, 1 failure (the message names what), 2 usage.
#include "cli_objects.hpp"

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "grasplab/storage/object_archive.hpp"
#include "grasplab/storage/store.hpp"
#include "grasplab/trials/object_intake.hpp"

namespace grasplab::cli {
namespace {

namespace fs = std::filesystem;

constexpr const char* kUsage =
    "usage: grasplab objects <command> --db LOCATION [options]\n"
    "  add PATH             upload an object: a .zip / .tar.gz archive, a folder, or the\n"
    "                       description .json in its folder (docs/object-description.md)\n"
    "  list [--json]        the library's objects, every version\n"
    "  show OBJECT [--json] [--previews DIR]   one object (ID, NAME or NAME@VERSION);\n"
    "                       --previews writes its turntable PNGs into DIR\n"
    "  remove OBJECT        delete one version (ID or NAME@VERSION); refused while an\n"
    "                       object set lists it\n"
    "  set-add SET MEMBER...  a named object set (an environment's object_set, 'learn\n"
    "                       generate --object-set'): members are catalog names, library\n"
    "                       objects as NAME (newest), NAME@VERSION or #ID, in placement order;\n"
    "                       --varied-poses: its scenes lay each object as its description's\n"
    "                       resting rule allows (upright, any stable face, free)\n"
    "  sets [--json]        the object sets with their scene objects and problems\n"
    "  set-remove SET       delete a set; refused while an environment names it\n";

int fail(const std::string& cmd, const Error& e) {
  std::fprintf(stderr, "grasplab objects %s: %s\n", cmd.c_str(), e.to_string().c_str());
  return 1;
}

Result<std::vector<std::uint8_t>> read_file(const fs::path& p, std::size_t max) {
  std::error_code ec;
  const auto size = fs::file_size(p, ec);
  if (ec) return make_error("not_found", "cannot read " + p.string(), "path");
  if (size > max)
    return make_error("invalid_argument",
                      p.string() + " is more than " + std::to_string(max) + " bytes", "path");
  std::ifstream f(p, std::ios::binary);
  std::vector<std::uint8_t> out((std::istreambuf_iterator<char>(f)),
                                std::istreambuf_iterator<char>());
  if (!f && !f.eof()) return make_error("io_error", "cannot read " + p.string(), "path");
  return out;
}

// The regular files under dir (relative paths), with the archive limits.
Result<std::vector<storage::ObjectFile>> read_folder(const fs::path& dir) {
  const storage::ArchiveLimits lim;
  std::vector<storage::ObjectFile> out;
  std::size_t total = 0;
  std::error_code ec;
  for (auto it = fs::recursive_directory_iterator(dir, ec);
       !ec && it != fs::recursive_directory_iterator(); it.increment(ec)) {
    const fs::path rel = it->path().lexically_relative(dir);
    if (it->is_symlink())
      return make_error("invalid_argument", rel.string() + " is a symbolic link", "path");
    if (it->is_directory()) continue;
    if (!it->is_regular_file())
      return make_error("invalid_argument", rel.string() + " is not a regular file", "path");
    if (out.size() >= lim.max_files)
      return make_error("invalid_argument",
                        "more than " + std::to_string(lim.max_files) + " files in " + dir.string(),
                        "path");
    auto bytes = read_file(it->path(), lim.max_file_bytes);
    if (!bytes.ok()) return bytes.error();
    total += bytes->size();
    if (total > lim.max_total_bytes)
      return make_error("invalid_argument", "the files of " + dir.string() + " are too big",
                        "path");
    out.push_back({rel.generic_string(), std::move(*bytes)});
  }
  if (ec)
    return make_error("io_error", "cannot list " + dir.string() + ": " + ec.message(), "path");
  return out;
}

nlohmann::json object_json(const storage::LibraryObject& o) {
  return {{"id", o.id},
          {"name", o.name},
          {"version", o.version},
          {"description_file", o.description_file},
          {"extent_m", {o.extent_m.x, o.extent_m.y, o.extent_m.z}},
          {"mass_kg", o.mass_kg},
          {"hull_count", o.hull_count},
          {"file_count", o.file_count},
          {"total_bytes", o.total_bytes},
          {"preview_count", o.preview_count},
          {"created_at_ms", o.created_at_ms}};
}

void print_object(const storage::LibraryObject& o) {
  std::printf(
      "%s@%lld (id %lld): %.1f x %.1f x %.1f cm, %.3f kg, %lld convex hulls, %lld files "
      "(%lld bytes), %lld previews\n",
      o.name.c_str(), static_cast<long long>(o.version), static_cast<long long>(o.id),
      o.extent_m.x * 100, o.extent_m.y * 100, o.extent_m.z * 100, o.mass_kg,
      static_cast<long long>(o.hull_count), static_cast<long long>(o.file_count),
      static_cast<long long>(o.total_bytes), static_cast<long long>(o.preview_count));
}

// ID, NAME (newest version) or NAME@VERSION.
Result<storage::LibraryObject> resolve(storage::Store& s, const std::string& ref,
                                       bool need_version) {
  const bool numeric = !ref.empty() && ref.find_first_not_of("0123456789") == std::string::npos;
  if (numeric) return s.objects().get_object(std::stoll(ref.substr(0, 18)));
  const std::size_t at = ref.find('@');
  if (at == std::string::npos) {
    if (need_version)
      return make_error("invalid_argument", "name the version to remove: " + ref + "@N", "object");
    return s.objects().find_object(ref, std::nullopt);
  }
  const std::string v = ref.substr(at + 1);
  if (v.empty() || v.size() > 18 || v.find_first_not_of("0123456789") != std::string::npos)
    return make_error("invalid_argument", "version of " + ref + " is not a number", "object");
  return s.objects().find_object(ref.substr(0, at), std::stoll(v));
}

using Clock = std::chrono::system_clock;

nlohmann::json set_json(storage::Store& s, const storage::ObjectSet& set) {
  nlohmann::json members = nlohmann::json::array();
  for (const storage::ObjectSetMember& m : set.members) {
    if (m.builtin)
      members.push_back({{"builtin", *m.builtin}});
    else
      members.push_back({{"object_id", m.object_id.value_or(0)},
                         {"object_name", m.object_name},
                         {"object_version", m.object_version}});
  }
  nlohmann::json j = {{"id", set.id},
                      {"name", set.name},
                      {"members", members},
                      {"poses", set.varied_poses ? "varied" : "upright"}};
  Result<trials::ResolvedObjectSet> r = trials::resolve_object_set(s, set.name);
  if (r.ok()) {
    nlohmann::json names = nlohmann::json::array();
    for (const sim::ObjectSpec& o : r->objects) names.push_back(o.name);
    j["objects"] = names;
    j["problems"] = r->problems;
  } else {
    j["error"] = r.error().to_string();
  }
  return j;
}

// set-add / sets / set-remove
int set_command(storage::Store& s, const std::string& cmd, const std::string& name,
                const std::vector<std::string>& members, bool json, bool varied_poses) {
  if (cmd == "sets") {
    auto all = s.objects().list_sets();
    if (!all.ok()) return fail(cmd, all.error());
    nlohmann::json arr = nlohmann::json::array();
    for (const storage::ObjectSet& set : *all) arr.push_back(set_json(s, set));
    if (json) {
      std::printf("%s\n", arr.dump(2).c_str());
      return 0;
    }
    if (arr.empty()) std::printf("no object sets\n");
    for (const nlohmann::json& j : arr) {
      std::printf("%s (id %lld%s):", j["name"].get<std::string>().c_str(),
                  static_cast<long long>(j["id"].get<std::int64_t>()),
                  j["poses"] == "varied" ? ", varied poses" : "");
      if (j.contains("objects"))
        for (const auto& n : j["objects"]) std::printf(" %s", n.get<std::string>().c_str());
      else
        std::printf(" cannot be loaded: %s", j["error"].get<std::string>().c_str());
      std::printf("\n");
      if (j.contains("problems"))
        for (const auto& p : j["problems"])
          std::printf("  warning: %s\n", p.get<std::string>().c_str());
    }
    return 0;
  }
  if (cmd == "set-remove") {
    auto set = s.objects().find_set(name);
    if (!set.ok()) return fail(cmd, set.error());
    if (Status st = s.objects().delete_set(set->id); !st.ok()) return fail(cmd, st.error());
    std::printf("removed object set %s (id %lld)\n", set->name.c_str(),
                static_cast<long long>(set->id));
    return 0;
  }
  // set-add
  if (Status st = trials::check_object_set_name(name); !st.ok()) return fail(cmd, st.error());
  storage::NewObjectSet ns;
  ns.name = name;
  ns.varied_poses = varied_poses;
  ns.created_at_ms =
      std::chrono::duration_cast<std::chrono::milliseconds>(Clock::now().time_since_epoch())
          .count();
  const std::vector<std::string> catalog = trials::builtin_object_names();
  for (const std::string& m : members) {
    storage::ObjectSetMember member;
    if (m.starts_with("#")) {
      auto o = resolve(s, m.substr(1), false);
      if (!o.ok()) return fail(cmd, o.error());
      member.object_id = o->id;
    } else if (std::find(catalog.begin(), catalog.end(), m) != catalog.end()) {
      member.builtin = m;
    } else {
      auto o = resolve(s, m, false);
      if (!o.ok()) {
        Error e = o.error();
        e.message =
            "'" + m + "' is neither a catalog object nor a library object (" + e.message + ")";
        return fail(cmd, e);
      }
      member.object_id = o->id;
    }
    ns.members.push_back(std::move(member));
  }
  auto created = s.objects().create_set(ns);
  if (!created.ok()) return fail(cmd, created.error());
  nlohmann::json j = set_json(s, *created);
  if (j.contains("error")) {
    // the members do not make a scene together (e.g. two objects of one name)
    (void)s.objects().delete_set(created->id);
    return fail(cmd, make_error("invalid_argument", j["error"].get<std::string>(), "members"));
  }
  if (json) {
    std::printf("%s\n", j.dump(2).c_str());
  } else {
    std::printf("object set %s (id %lld%s):", name.c_str(), static_cast<long long>(created->id),
                varied_poses ? ", varied poses" : "");
    for (const auto& n : j["objects"]) std::printf(" %s", n.get<std::string>().c_str());
    std::printf("\n");
    for (const auto& p : j["problems"])
      std::printf("  warning: %s\n", p.get<std::string>().c_str());
  }
  return 0;
}

}  // namespace

int run_objects_command(int argc, char** argv) {
  if (argc < 2) {
    std::fputs(kUsage, stderr);
    return 2;
  }
  const std::string cmd = argv[1];
  std::string db, previews, target;
  std::vector<std::string> members;  // set-add: positionals after the set name
  bool json = false, varied_poses = false;
  for (int i = 2; i < argc; ++i) {
    const std::string a = argv[i];
    if ((a == "--db" || a == "--previews") && i + 1 < argc) {
      (a == "--db" ? db : previews) = argv[++i];
    } else if (a == "--json") {
      json = true;
    } else if (a == "--varied-poses" && cmd == "set-add") {
      varied_poses = true;
    } else if (!a.starts_with("--") && target.empty()) {
      target = a;
    } else if (!a.starts_with("--") && cmd == "set-add" &&
               members.size() < storage::kMaxSetMembers) {
      members.push_back(a);
    } else {
      std::fprintf(stderr, "grasplab objects: unknown or incomplete option '%s'\n%s", a.c_str(),
                   kUsage);
      return 2;
    }
  }
  if (db.empty()) {
    std::fprintf(stderr, "grasplab objects: --db is required\n%s", kUsage);
    return 2;
  }
  if ((cmd == "add" || cmd == "show" || cmd == "remove") && target.empty()) {
    std::fprintf(stderr, "grasplab objects %s: name the object\n%s", cmd.c_str(), kUsage);
    return 2;
  }
  if ((cmd == "set-add" && members.empty()) || (cmd == "set-remove" && target.empty())) {
    std::fprintf(stderr, "grasplab objects %s: name the set%s\n%s", cmd.c_str(),
                 cmd == "set-add" ? " and its members" : "", kUsage);
    return 2;
  }
  if (cmd != "add" && cmd != "list" && cmd != "show" && cmd != "remove" && cmd != "set-add" &&
      cmd != "sets" && cmd != "set-remove") {
    std::fprintf(stderr, "grasplab objects: unknown command '%s'\n%s", cmd.c_str(), kUsage);
    return 2;
  }
  auto store = storage::open_store(db);
  if (!store.ok()) return fail(cmd, store.error());
  storage::Store& s = **store;

  if (cmd == "add") {
    const fs::path p(target);
    Result<std::vector<storage::ObjectFile>> files = std::vector<storage::ObjectFile>{};
    trials::IntakeOptions opt;
    std::error_code ec;
    if (fs::is_directory(p, ec)) {
      files = read_folder(p);
    } else if (p.extension() == ".json") {
      files = read_folder(p.parent_path().empty() ? fs::path(".") : p.parent_path());
      opt.description_file = p.filename().string();
    } else {
      auto bytes = read_file(p, storage::ArchiveLimits{}.max_archive_bytes);
      if (!bytes.ok()) return fail(cmd, bytes.error());
      files = storage::read_object_archive(*bytes);
    }
    if (!files.ok()) return fail(cmd, files.error());
    auto in = trials::intake_object(*files, opt);
    if (!in.ok()) return fail(cmd, in.error());
    using namespace std::chrono;
    in->object.created_at_ms =
        duration_cast<milliseconds>(system_clock::now().time_since_epoch()).count();
    auto added = s.objects().add_object(in->object);
    if (!added.ok()) return fail(cmd, added.error());
    if (json) {
      nlohmann::json j = object_json(*added);
      j["problems"] = in->problems;
      std::printf("%s\n", j.dump(2).c_str());
    } else {
      std::printf("added ");
      print_object(*added);
      for (const std::string& why : in->problems) std::printf("  warning: %s\n", why.c_str());
    }
    return 0;
  }
  if (cmd == "list") {
    auto all = s.objects().list_objects();
    if (!all.ok()) return fail(cmd, all.error());
    if (json) {
      nlohmann::json j = nlohmann::json::array();
      for (const auto& o : *all) j.push_back(object_json(o));
      std::printf("%s\n", j.dump(2).c_str());
    } else {
      if (all->empty()) std::printf("the object library is empty\n");
      for (const auto& o : *all) print_object(o);
    }
    return 0;
  }
  if (cmd == "set-add" || cmd == "sets" || cmd == "set-remove")
    return set_command(s, cmd, target, members, json, varied_poses);
  auto o = resolve(s, target, cmd == "remove");
  if (!o.ok()) return fail(cmd, o.error());
  if (cmd == "remove") {
    if (Status st = s.objects().delete_object(o->id); !st.ok()) return fail(cmd, st.error());
    std::printf("removed %s@%lld (id %lld)\n", o->name.c_str(), static_cast<long long>(o->version),
                static_cast<long long>(o->id));
    return 0;
  }
  // show
  if (json) {
    nlohmann::json j = object_json(*o);
    j["description"] = nlohmann::json::parse(o->description_json, nullptr, false);
    std::printf("%s\n", j.dump(2).c_str());
  } else {
    print_object(*o);
    auto files = s.objects().object_files(o->id);
    if (!files.ok()) return fail(cmd, files.error());
    for (const auto& f : *files) std::printf("  %s (%zu bytes)\n", f.path.c_str(), f.bytes.size());
  }
  if (!previews.empty()) {
    std::error_code ec;
    fs::create_directories(previews, ec);
    for (std::int64_t n = 0; n < o->preview_count; ++n) {
      auto png = s.objects().object_preview(o->id, n);
      if (!png.ok()) return fail(cmd, png.error());
      const fs::path out = fs::path(previews) / (o->name + "_" + std::to_string(o->version) + "_" +
                                                 std::to_string(n) + ".png");
      std::ofstream f(out, std::ios::binary);
      f.write(reinterpret_cast<const char*>(png->data()),
              static_cast<std::streamsize>(png->size()));
      if (!f) return fail(cmd, make_error("io_error", "cannot write " + out.string(), "previews"));
      if (!json) std::printf("wrote %s\n", out.string().c_str());
    }
  }
  return 0;
}

}  // namespace grasplab::cli
