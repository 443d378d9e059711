// The object library routes (issue 16, docs/api.md "Object library"):
// researchers upload their own objects (an archive, or the files of a folder
// as multipart/form-data), see their properties and preview turntable, and
// build object sets of built-in and library objects for environments. Every
// route is `researcher`. Uploads go through ObjectServices (the importer and
// the scene checks live in the simulator, which this library does not link);
// without the live lab those routes answer 503 `unavailable`.
#include <algorithm>
#include <cctype>
#include <set>
#include <span>
#include <string_view>

#include "app_impl.hpp"
#include "grasplab/storage/object_archive.hpp"

namespace grasplab::server {

namespace {

constexpr std::size_t kMaxPartHeaderBytes = 8 * 1024;  // one part's header block
constexpr std::size_t kMaxBoundary = 70;               // RFC 2046

HttpResponse unavailable() {
  return error_reply(503, "unavailable", "the object library needs the live lab");
}

HttpResponse no_content() {
  HttpResponse r;
  r.status = 204;
  r.content_type.clear();
  return r;
}

// Validation errors of an upload or a set keep their code and field and are
// 400; storage and server failures keep their own status.
HttpResponse bad_input(const Error& e) {
  if (e.code == "io_error" || e.code == "busy" || e.code == "internal" || e.code == "conflict" ||
      e.code == "unavailable")
    return error_reply(e);
  return error_reply(400, e.code, e.message, e.field);
}

std::string lower(std::string s) {
  for (char& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return s;
}

std::string_view trim(std::string_view s) {
  while (!s.empty() && (s.front() == ' ' || s.front() == '\t')) s.remove_prefix(1);
  while (!s.empty() && (s.back() == ' ' || s.back() == '\t')) s.remove_suffix(1);
  return s;
}

// `type/subtype` of a Content-Type header, lower case, and its parameters
// (names lower case, values unquoted).
struct MediaType {
  std::string type;
  std::vector<std::pair<std::string, std::string>> params;
  std::optional<std::string> param(const std::string& name) const {
    for (const auto& [k, v] : params)
      if (k == name) return v;
    return std::nullopt;
  }
};

// Splits `a; b="x;y"; c=d` at the semicolons outside quotes.
std::vector<std::string_view> split_params(std::string_view s) {
  std::vector<std::string_view> out;
  bool quoted = false;
  std::size_t start = 0;
  for (std::size_t i = 0; i <= s.size(); ++i) {
    if (i < s.size() && s[i] == '"') quoted = !quoted;
    if (i == s.size() || (s[i] == ';' && !quoted)) {
      out.push_back(trim(s.substr(start, i - start)));
      start = i + 1;
    }
  }
  return out;
}

MediaType parse_media_type(std::string_view header) {
  MediaType m;
  auto parts = split_params(header);
  if (parts.empty()) return m;
  m.type = lower(std::string(parts[0]));
  for (std::size_t i = 1; i < parts.size(); ++i) {
    const auto eq = parts[i].find('=');
    if (eq == std::string_view::npos) continue;
    std::string name = lower(std::string(trim(parts[i].substr(0, eq))));
    std::string_view v = trim(parts[i].substr(eq + 1));
    if (v.size() >= 2 && v.front() == '"' && v.back() == '"') v = v.substr(1, v.size() - 2);
    m.params.emplace_back(std::move(name), std::string(v));
  }
  return m;
}

// ---- multipart/form-data ----------------------------------------------------------
// The files of a folder upload: every part with a filename is a file whose
// filename is its relative path ("mug/mesh/mug.obj"); a part named
// "description" without a filename may name the description JSON. Any other
// part, a part without a name, a duplicate path, more than kMaxObjectFiles
// files or more than kMaxObjectBytes in all is refused (bad_request, field
// "multipart", naming the part).
struct MultipartUpload {
  std::vector<storage::ObjectFile> files;
  std::string description_file;
};

Result<MultipartUpload> parse_multipart(std::string_view body, const std::string& boundary) {
  auto bad = [](const std::string& what) {
    return make_error("bad_request", "multipart body: " + what, "multipart");
  };
  if (boundary.empty() || boundary.size() > kMaxBoundary)
    return bad("the Content-Type boundary must be 1.." + std::to_string(kMaxBoundary) +
               " characters");
  const std::string delim = "--" + boundary;
  const std::string next_delim = "\r\n" + delim;
  MultipartUpload up;
  std::set<std::string> paths;
  std::size_t total = 0;
  std::size_t pos = 0;
  if (body.substr(0, delim.size()) != delim) {
    // a preamble before the first boundary is allowed (RFC 2046)
    const auto first = body.find(next_delim);
    if (first == std::string_view::npos) return bad("no boundary '" + boundary + "' found");
    pos = first + 2;
  }
  pos += delim.size();
  for (std::size_t part = 0;; ++part) {
    if (body.substr(pos, 2) == "--") break;  // the closing boundary
    // transport padding, then the line end of the boundary line
    while (pos < body.size() && (body[pos] == ' ' || body[pos] == '\t')) ++pos;
    if (body.substr(pos, 2) != "\r\n")
      return bad("part " + std::to_string(part) + ": a boundary line must end in CRLF");
    pos += 2;
    if (part >= storage::kMaxObjectFiles + 1)
      return bad("more than " + std::to_string(storage::kMaxObjectFiles) + " files");
    const auto hdr_end = body.find("\r\n\r\n", pos);
    if (hdr_end == std::string_view::npos || hdr_end - pos > kMaxPartHeaderBytes)
      return bad("part " + std::to_string(part) + ": its headers do not end within " +
                 std::to_string(kMaxPartHeaderBytes) + " bytes");
    std::string_view headers = body.substr(pos, hdr_end - pos);
    std::optional<std::string> name, filename;
    while (!headers.empty()) {
      const auto eol = headers.find("\r\n");
      std::string_view line = headers.substr(0, eol);
      headers = eol == std::string_view::npos ? std::string_view{} : headers.substr(eol + 2);
      const auto colon = line.find(':');
      if (colon == std::string_view::npos)
        return bad("part " + std::to_string(part) + ": malformed header line");
      if (lower(std::string(trim(line.substr(0, colon)))) != "content-disposition") continue;
      const MediaType cd = parse_media_type(line.substr(colon + 1));
      if (cd.type != "form-data")
        return bad("part " + std::to_string(part) + ": Content-Disposition must be form-data");
      name = cd.param("name");
      filename = cd.param("filename");
    }
    if (!name) return bad("part " + std::to_string(part) + " has no Content-Disposition name");
    const std::size_t data_start = hdr_end + 4;
    const auto data_end = body.find(next_delim, data_start);
    if (data_end == std::string_view::npos)
      return bad("part " + std::to_string(part) + " ('" + name->substr(0, 100) +
                 "') is not closed by the boundary (truncated body?)");
    std::string_view data = body.substr(data_start, data_end - data_start);
    pos = data_end + next_delim.size();
    if (!filename) {
      if (*name != "description")
        return bad("unexpected field '" + name->substr(0, 100) +
                   "' (only files and 'description' are accepted)");
      if (data.size() > storage::kMaxObjectFilePath)
        return bad("the description path is longer than " +
                   std::to_string(storage::kMaxObjectFilePath) + " bytes");
      up.description_file = std::string(data);
      continue;
    }
    if (up.files.size() >= storage::kMaxObjectFiles)
      return bad("more than " + std::to_string(storage::kMaxObjectFiles) + " files");
    if (auto st = storage::check_object_file_path("multipart", *filename); !st)
      return make_error("bad_request",
                        "multipart file '" + filename->substr(0, 300) + "': " + st.error().message,
                        "multipart");
    if (!paths.insert(*filename).second) return bad("the file '" + *filename + "' is sent twice");
    total += data.size();
    if (total > storage::kMaxObjectBytes)
      return bad("the files are more than " + std::to_string(storage::kMaxObjectBytes) +
                 " bytes in all");
    up.files.push_back({*filename, std::vector<std::uint8_t>(data.begin(), data.end())});
  }
  if (up.files.empty()) return bad("no file part (each file needs a filename)");
  // A folder upload names every file under the folder ("mug/mug.json"): the
  // one top-level directory holding everything is stripped, as for archives.
  std::string top;
  bool common = true;
  for (const auto& f : up.files) {
    const auto slash = f.path.find('/');
    if (slash == std::string::npos) {
      common = false;
      break;
    }
    const std::string first = f.path.substr(0, slash);
    if (top.empty()) top = first;
    if (first != top) {
      common = false;
      break;
    }
  }
  if (common && !top.empty()) {
    for (auto& f : up.files) f.path = f.path.substr(top.size() + 1);
    if (up.description_file.rfind(top + "/", 0) == 0)
      up.description_file = up.description_file.substr(top.size() + 1);
  }
  return up;
}

// ---- JSON views -------------------------------------------------------------------

json object_json(const storage::LibraryObject& o) {
  json urls = json::array();
  for (std::int64_t n = 0; n < o.preview_count; ++n)
    urls.push_back("/api/objects/" + std::to_string(o.id) + "/previews/" + std::to_string(n));
  return {{"id", o.id},
          {"name", o.name},
          {"version", o.version},
          {"description_file", o.description_file},
          {"extent_m", {{"x", o.extent_m.x}, {"y", o.extent_m.y}, {"z", o.extent_m.z}}},
          {"mass_kg", o.mass_kg},
          {"hull_count", o.hull_count},
          {"file_count", o.file_count},
          {"total_bytes", o.total_bytes},
          {"preview_count", o.preview_count},
          {"preview_urls", urls},
          {"created_by", o.created_by ? json(*o.created_by) : json(nullptr)},
          {"created_at_ms", o.created_at_ms}};
}

json set_json(const storage::ObjectSet& s) {
  json members = json::array();
  for (const auto& m : s.members) {
    if (m.builtin) {
      members.push_back({{"builtin", *m.builtin}});
    } else {
      members.push_back({{"object_id", m.object_id ? json(*m.object_id) : json(nullptr)},
                         {"object_name", m.object_name},
                         {"object_version", m.object_version}});
    }
  }
  return {{"id", s.id},
          {"name", s.name},
          {"members", members},
          {"poses", s.varied_poses ? "varied" : "upright"},
          {"created_by", s.created_by ? json(*s.created_by) : json(nullptr)},
          {"created_at_ms", s.created_at_ms}};
}

// ---- objects ------------------------------------------------------------------------

}  // namespace

bool is_archive_content_type(const HttpRequest& req) {
  const std::string t = parse_media_type(req.header("content-type")).type;
  return t == "application/zip" || t == "application/gzip" || t == "application/x-gzip" ||
         t == "application/x-tar" || t == "application/x-compressed-tar" ||
         t == "application/octet-stream";
}

namespace {

HttpResponse upload_object(RequestContext& ctx) {
  const ObjectServices& svc = ctx.app.object_services;
  std::string description;
  if (auto d = ctx.req.query_param("description")) {
    if (auto st = storage::check_object_file_path("description", *d); !st)
      return bad_input(st.error());
    description = *d;
  }
  const MediaType ct = parse_media_type(ctx.req.header("content-type"));
  const bool archive_type = is_archive_content_type(ctx.req);
  if (!archive_type && ct.type != "multipart/form-data")
    return error_reply(415, "unsupported_media_type",
                       "an object upload is an archive (application/zip, application/gzip, "
                       "application/x-tar, application/octet-stream) or multipart/form-data",
                       "content-type");
  if (!svc.intake) return unavailable();
  std::vector<storage::ObjectFile> files;
  if (ct.type == "multipart/form-data") {
    auto up = parse_multipart(ctx.req.body, ct.param("boundary").value_or(""));
    if (!up) return bad_input(up.error());
    files = std::move(up->files);
    if (description.empty()) description = std::move(up->description_file);
  } else {
    if (ctx.req.body.empty())
      return error_reply(400, "bad_request", "the body must be the object's archive", "archive");
    const auto* p = reinterpret_cast<const std::uint8_t*>(ctx.req.body.data());
    auto read = storage::read_object_archive(std::span<const std::uint8_t>(p, ctx.req.body.size()));
    if (!read) return bad_input(read.error());
    files = std::move(*read);
  }
  auto in = svc.intake(files, description);
  if (!in) return bad_input(in.error());
  in->object.created_by = ctx.who->user.id;
  in->object.created_at_ms = ctx.now_ms();
  auto added = ctx.db().objects().add_object(in->object);
  if (!added) return bad_input(added.error());
  json j = object_json(*added);
  j["problems"] = in->problems;
  return json_reply(201, {{"object", j}});
}

HttpResponse list_objects(RequestContext& ctx) {
  TRY_ASSIGN(list, ctx.db().objects().list_objects());
  json arr = json::array();
  for (const auto& o : list) arr.push_back(object_json(o));
  return json_reply(200, {{"objects", arr}});
}

HttpResponse get_object(RequestContext& ctx) {
  TRY_ASSIGN(id, ctx.id("id"));
  TRY_ASSIGN(o, ctx.db().objects().get_object(id));
  TRY_ASSIGN(files, ctx.db().objects().object_files(o.id));
  json j = object_json(o);
  json fa = json::array();
  for (const auto& f : files) fa.push_back({{"path", f.path}, {"bytes", f.bytes.size()}});
  j["files"] = fa;
  j["description"] = json::parse(o.description_json, nullptr, false);
  if (j["description"].is_discarded()) j["description"] = nullptr;
  return json_reply(200, {{"object", j}});
}

HttpResponse object_preview(RequestContext& ctx) {
  TRY_ASSIGN(id, ctx.id("id"));
  const std::string& ns = ctx.params.at("n");
  if (ns.empty() || ns.size() > 2 || ns.find_first_not_of("0123456789") != std::string::npos)
    return error_reply(404, "not_found", "no preview '" + ns.substr(0, 20) + "'", "n");
  TRY_ASSIGN(png, ctx.db().objects().object_preview(id, std::stoll(ns)));
  HttpResponse r;
  r.content_type = "image/png";
  r.body.assign(png.begin(), png.end());
  // an object version never changes (a new upload is a new id)
  r.set_header("Cache-Control", "private, max-age=3600");
  return r;
}

HttpResponse delete_object(RequestContext& ctx) {
  TRY_ASSIGN(id, ctx.id("id"));
  TRY_ASSIGN(o, ctx.db().objects().get_object(id));
  TRY_STATUS(ctx.db().objects().delete_object(o.id));
  return no_content();
}

// ---- object sets ----------------------------------------------------------------------

// The set with the objects it places and their problems (check_set).
Result<json> checked_set_json(RequestContext& ctx, const storage::ObjectSet& s) {
  auto c = ctx.app.object_services.check_set(ctx.db(), s.name);
  if (!c) return c.error();
  json j = set_json(s);
  j["objects"] = c->objects;
  j["problems"] = c->problems;
  return j;
}

HttpResponse create_set(RequestContext& ctx) {
  const ObjectServices& svc = ctx.app.object_services;
  TRY_ASSIGN(b, JsonBody::parse(ctx.req.body, {"name", "members", "poses"}));
  auto name_r = b.string("name", 1, storage::kMaxName, true);
  if (!name_r) return bad_input(name_r.error());
  const std::string name = **name_r;
  auto poses_r = b.string("poses", 1, 16, false);
  if (!poses_r) return bad_input(poses_r.error());
  const std::string poses = poses_r->value_or("upright");
  if (poses != "upright" && poses != "varied")
    return error_reply(400, "invalid_argument",
                       "poses must be 'upright' (every object stands as described) or 'varied' "
                       "(each object lies as its description's resting rule allows)",
                       "poses");
  if (!svc.check_set) return unavailable();
  auto is_in = [](const std::vector<std::string>& v, const std::string& x) {
    return std::find(v.begin(), v.end(), x) != v.end();
  };
  if (is_in(svc.builtin_sets, name) || name == "paper10")
    return error_reply(400, "invalid_argument",
                       "'" + name + "' is a built-in object set; choose another name", "name");
  if (is_in(svc.builtin_objects, name))
    return error_reply(400, "invalid_argument",
                       "'" + name + "' is a built-in object's name; choose another set name",
                       "name");
  if (name.find(',') != std::string::npos)
    return error_reply(400, "invalid_argument",
                       "a set name may not contain ',' (object_set lists use it)", "name");
  const json& raw = b.raw();
  if (!raw.contains("members") || !raw["members"].is_array())
    return error_reply(400, "invalid_argument", "members must be an array", "members");
  const json& members = raw["members"];
  if (members.empty() || members.size() > storage::kMaxSetMembers)
    return error_reply(400, "invalid_argument",
                       "a set has 1.." + std::to_string(storage::kMaxSetMembers) + " members",
                       "members");
  storage::NewObjectSet ns;
  ns.name = name;
  ns.varied_poses = poses == "varied";
  ns.created_by = ctx.who->user.id;
  ns.created_at_ms = ctx.now_ms();
  for (std::size_t i = 0; i < members.size(); ++i) {
    const json& m = members[i];
    const std::string f = "members[" + std::to_string(i) + "]";
    if (!m.is_object()) return error_reply(400, "invalid_argument", f + " must be an object", f);
    for (const auto& [k, v] : m.items())
      if (k != "builtin" && k != "object_id" && k != "object" && k != "version")
        return error_reply(400, "unknown_field", f + " has an unknown field '" + k + "'",
                           f + "." + k);
    const int kinds =
        int(m.contains("builtin")) + int(m.contains("object_id")) + int(m.contains("object"));
    if (kinds != 1)
      return error_reply(400, "invalid_argument",
                         f + " must have exactly one of builtin, object_id, object", f);
    if (m.contains("version") && !m.contains("object"))
      return error_reply(400, "invalid_argument", f + ".version goes with object", f + ".version");
    storage::ObjectSetMember sm;
    if (m.contains("builtin")) {
      if (!m["builtin"].is_string() || !is_in(svc.builtin_objects, m["builtin"].get<std::string>()))
        return error_reply(
            400, "invalid_argument",
            f + ".builtin: " +
                (m["builtin"].is_string() ? "'" + m["builtin"].get<std::string>().substr(0, 100) +
                                                "' is not a built-in object"
                                          : std::string("must be a string")),
            f + ".builtin");
      sm.builtin = m["builtin"].get<std::string>();
    } else if (m.contains("object_id")) {
      if (!m["object_id"].is_number_integer() || m["object_id"].get<std::int64_t>() < 1)
        return error_reply(400, "invalid_argument", f + ".object_id must be a positive integer",
                           f + ".object_id");
      auto o = ctx.db().objects().get_object(m["object_id"].get<std::int64_t>());
      if (!o) {
        if (o.error().code != "not_found") return error_reply(o.error());
        return error_reply(400, "invalid_argument",
                           f + ".object_id: no library object " +
                               std::to_string(m["object_id"].get<std::int64_t>()),
                           f + ".object_id");
      }
      sm.object_id = o->id;
    } else {
      if (!m["object"].is_string() || m["object"].get<std::string>().empty())
        return error_reply(400, "invalid_argument", f + ".object must be an object's name",
                           f + ".object");
      std::optional<std::int64_t> version;
      if (m.contains("version")) {
        if (!m["version"].is_number_integer() || m["version"].get<std::int64_t>() < 1)
          return error_reply(400, "invalid_argument", f + ".version must be a positive integer",
                             f + ".version");
        version = m["version"].get<std::int64_t>();
      }
      const std::string oname = m["object"].get<std::string>();
      auto o = ctx.db().objects().find_object(oname, version);
      if (!o) {
        if (o.error().code != "not_found") return error_reply(o.error());
        return error_reply(400, "invalid_argument",
                           f + ".object: no library object '" + oname.substr(0, 100) + "'" +
                               (version ? " version " + std::to_string(*version) : ""),
                           f + ".object");
      }
      sm.object_id = o->id;
    }
    ns.members.push_back(std::move(sm));
  }
  auto created = ctx.db().objects().create_set(ns);
  if (!created) return bad_input(created.error());
  auto j = checked_set_json(ctx, *created);
  if (!j) {
    // the set cannot make a scene (e.g. two members with one scene name)
    (void)ctx.db().objects().delete_set(created->id);
    Error e = j.error();
    if (e.field == "object_set") e.field = "members";
    return bad_input(e);
  }
  return json_reply(201, {{"set", *j}});
}

HttpResponse list_sets(RequestContext& ctx) {
  TRY_ASSIGN(list, ctx.db().objects().list_sets());
  json arr = json::array();
  for (const auto& s : list) arr.push_back(set_json(s));
  return json_reply(200, {{"sets", arr},
                          {"builtin_sets", ctx.app.object_services.builtin_sets},
                          {"builtin_objects", ctx.app.object_services.builtin_objects}});
}

HttpResponse get_set(RequestContext& ctx) {
  TRY_ASSIGN(id, ctx.id("id"));
  TRY_ASSIGN(s, ctx.db().objects().get_set(id));
  if (!ctx.app.object_services.check_set) return unavailable();
  auto j = checked_set_json(ctx, s);
  if (!j) {
    // a stored set that no longer resolves still shows, with the reason
    json out = set_json(s);
    out["objects"] = json::array();
    out["problems"] = json::array({j.error().message});
    return json_reply(200, {{"set", out}});
  }
  return json_reply(200, {{"set", *j}});
}

HttpResponse delete_set(RequestContext& ctx) {
  TRY_ASSIGN(id, ctx.id("id"));
  TRY_ASSIGN(s, ctx.db().objects().get_set(id));
  TRY_STATUS(ctx.db().objects().delete_set(s.id));
  return no_content();
}

}  // namespace

void register_object_routes(App::Impl& app) {
  auto& r = app.router;
  using A = Access;
  r.add("POST", "/api/objects", A::researcher,
        "upload a library object (archive body or multipart folder)", upload_object);
  r.add("GET", "/api/objects", A::researcher, "the object library, every version", list_objects);
  r.add("GET", "/api/objects/{id}", A::researcher, "one library object with its files", get_object);
  r.add("GET", "/api/objects/{id}/previews/{n}", A::researcher,
        "a library object's preview view n (PNG)", object_preview);
  r.add("DELETE", "/api/objects/{id}", A::researcher,
        "delete a library object version (refused while a set lists it)", delete_object);
  r.add("POST", "/api/object-sets", A::researcher,
        "create an object set of built-in and library objects", create_set);
  r.add("GET", "/api/object-sets", A::researcher, "object sets, built-in sets and objects",
        list_sets);
  r.add("GET", "/api/object-sets/{id}", A::researcher,
        "one object set with the objects it places and their problems", get_set);
  r.add("DELETE", "/api/object-sets/{id}", A::researcher,
        "delete an object set (refused while an environment names it)", delete_set);
}

}  // namespace grasplab::server
