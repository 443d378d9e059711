// Static files of the web pages from one root directory. Safe resolution:
// the request path is decoded by the network layer; segments "..", ".",
// empty names, hidden files (".x"), backslashes and NUL are refused, and the
// resolved file must lie inside the canonical root (symlinks out of it are
// refused). Directories serve their index.html. ETag from size and mtime;
// If-None-Match -> 304. HTML is not cached (no-cache), other files for an hour.
#pragma once

#include <cstdint>
#include <string>

#include "grasplab/server/http_types.hpp"

namespace grasplab::server {

inline constexpr std::uintmax_t kMaxStaticFileBytes = 64u * 1024 * 1024;

class StaticFiles {
 public:
  explicit StaticFiles(std::string root);  // empty root = nothing served (404)
  bool enabled() const { return !root_.empty(); }
  // GET/HEAD of `rel_path` ("index.html", "js/app.js", "" = root).
  HttpResponse serve(const HttpRequest& req, const std::string& rel_path) const;
  static std::string content_type_for(const std::string& path);

 private:
  std::string root_;  // canonical
};

}  // namespace grasplab::server
