#include "static_files.hpp"

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <system_error>

#include "json_util.hpp"

namespace grasplab::server {

namespace fs = std::filesystem;

StaticFiles::StaticFiles(std::string root) {
  if (root.empty()) return;
  std::error_code ec;
  auto canon = fs::canonical(root, ec);
  if (!ec && fs::is_directory(canon, ec)) root_ = canon.string();
}

std::string StaticFiles::content_type_for(const std::string& path) {
  const auto dot = path.rfind('.');
  const std::string ext = dot == std::string::npos ? "" : path.substr(dot + 1);
  if (ext == "html" || ext == "htm") return "text/html; charset=utf-8";
  if (ext == "js" || ext == "mjs") return "text/javascript; charset=utf-8";
  if (ext == "css") return "text/css; charset=utf-8";
  if (ext == "json" || ext == "map") return "application/json";
  if (ext == "svg") return "image/svg+xml";
  if (ext == "png") return "image/png";
  if (ext == "jpg" || ext == "jpeg") return "image/jpeg";
  if (ext == "gif") return "image/gif";
  if (ext == "ico") return "image/x-icon";
  if (ext == "webp") return "image/webp";
  if (ext == "wasm") return "application/wasm";
  if (ext == "woff2") return "font/woff2";
  if (ext == "woff") return "font/woff";
  if (ext == "txt") return "text/plain; charset=utf-8";
  if (ext == "glb") return "model/gltf-binary";
  if (ext == "gltf") return "model/gltf+json";
  return "application/octet-stream";
}

HttpResponse StaticFiles::serve(const HttpRequest& req, const std::string& rel_path) const {
  if (root_.empty()) return error_reply(404, "not_found", "no such page", "path");
  // refuse anything that is not a plain relative path
  std::string rel = rel_path;
  if (rel.find('\0') != std::string::npos || rel.find('\\') != std::string::npos ||
      rel.size() > 1024)
    return error_reply(404, "not_found", "no such page", "path");
  std::stringstream ss(rel);
  std::string seg;
  fs::path p = root_;
  while (std::getline(ss, seg, '/')) {
    if (seg.empty()) continue;
    if (seg == "." || seg == ".." || seg.front() == '.')
      return error_reply(404, "not_found", "no such page", "path");
    p /= seg;
  }
  std::error_code ec;
  if (fs::is_directory(p, ec)) p /= "index.html";
  auto canon = fs::canonical(p, ec);
  if (ec || !fs::is_regular_file(canon, ec))
    return error_reply(404, "not_found", "no such page", "path");
  const std::string cs = canon.string();
  if (cs.compare(0, root_.size(), root_) != 0 ||
      (cs.size() > root_.size() && cs[root_.size()] != '/'))
    return error_reply(404, "not_found", "no such page", "path");
  const auto size = fs::file_size(canon, ec);
  if (ec) return error_reply(404, "not_found", "no such page", "path");
  if (size > kMaxStaticFileBytes)
    return error_reply(500, "internal", "file too large to serve", "path");
  const auto mtime = fs::last_write_time(canon, ec).time_since_epoch().count();
  char etag[64];
  std::snprintf(etag, sizeof etag, "\"%llx-%llx\"", static_cast<unsigned long long>(size),
                static_cast<unsigned long long>(mtime));

  HttpResponse r;
  r.content_type = content_type_for(cs);
  r.set_header("ETag", etag);
  r.set_header("X-Content-Type-Options", "nosniff");
  const bool html = r.content_type.rfind("text/html", 0) == 0;
  r.set_header("Cache-Control", html ? "no-cache" : "public, max-age=3600");
  const std::string inm = req.header("if-none-match");
  if (!inm.empty() && (inm == etag || inm == "*")) {
    r.status = 304;
    return r;
  }
  std::ifstream in(canon, std::ios::binary);
  if (!in) return error_reply(404, "not_found", "no such page", "path");
  r.body.resize(static_cast<std::size_t>(size));
  in.read(r.body.data(), static_cast<std::streamsize>(size));
  r.body.resize(static_cast<std::size_t>(in.gcount()));
  return r;
}

}  // namespace grasplab::server
