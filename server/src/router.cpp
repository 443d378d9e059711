#include "router.hpp"

namespace grasplab::server {

std::string_view to_string(Access a) {
  switch (a) {
    case Access::undeclared:
      return "undeclared";
    case Access::public_:
      return "public";
    case Access::authenticated:
      return "authenticated";
    case Access::participant:
      return "participant";
    case Access::researcher:
      return "researcher";
    case Access::admin:
      return "admin";
  }
  return "undeclared";
}

namespace {
std::vector<std::string> split_path(const std::string& path) {
  std::vector<std::string> out;
  std::size_t i = 0;
  while (i < path.size()) {
    if (path[i] == '/') {
      ++i;
      continue;
    }
    const auto j = path.find('/', i);
    out.push_back(path.substr(i, j == std::string::npos ? std::string::npos : j - i));
    if (j == std::string::npos) break;
    i = j;
  }
  return out;
}

bool is_param(const std::string& s) {
  return s.size() > 2 && s.front() == '{' && s.back() == '}';
}
bool is_rest(const std::string& s) {
  return is_param(s) && s.size() > 5 && s.compare(s.size() - 4, 4, "...}") == 0;
}

// Matches segments; on success fills params.
bool match_segments(const Route& r, const std::vector<std::string>& segs, const std::string& path,
                    std::map<std::string, std::string>& params) {
  params.clear();
  for (std::size_t i = 0; i < r.segments.size(); ++i) {
    const auto& p = r.segments[i];
    if (is_rest(p)) {
      // the rest of the path after the fixed prefix (may be empty)
      std::string rest;
      for (std::size_t k = i; k < segs.size(); ++k) {
        if (!rest.empty()) rest += "/";
        rest += segs[k];
      }
      if (!path.empty() && path.back() == '/' && !rest.empty()) rest += "/";
      params[p.substr(1, p.size() - 5)] = rest;
      return true;
    }
    if (i >= segs.size()) return false;
    if (is_param(p)) {
      params[p.substr(1, p.size() - 2)] = segs[i];
    } else if (p != segs[i]) {
      return false;
    }
  }
  return segs.size() == r.segments.size();
}
}  // namespace

void Router::add(std::string method, std::string pattern, Access access, std::string summary,
                 RouteHandler handler) {
  Route r;
  r.segments = split_path(pattern);
  r.info = RouteInfo{std::move(method), std::move(pattern), access, std::move(summary)};
  r.handler = std::move(handler);
  routes_.push_back(std::move(r));
}

RouteMatch Router::match(const std::string& method, const std::string& path) const {
  RouteMatch m;
  const auto segs = split_path(path);
  const std::string want = method == "HEAD" ? "GET" : method;
  std::map<std::string, std::string> params;
  // exact (parameter-free) routes first, then the rest in table order
  for (int pass = 0; pass < 2; ++pass) {
    for (const auto& r : routes_) {
      const bool has_param = r.info.pattern.find('{') != std::string::npos;
      if ((pass == 0) == has_param) continue;
      if (!match_segments(r, segs, path, params)) continue;
      if (r.info.method == want) {
        if (m.route == nullptr) {
          m.route = &r;
          m.params = params;
        }
      } else if (!is_rest(r.segments.empty() ? std::string() : r.segments.back())) {
        if (m.allowed_methods.find(r.info.method) == std::string::npos) {
          if (!m.allowed_methods.empty()) m.allowed_methods += ", ";
          m.allowed_methods += r.info.method;
        }
      }
    }
    if (m.route) break;
  }
  if (!m.route && !m.allowed_methods.empty()) m.method_mismatch = true;
  if (m.route) m.method_mismatch = false;
  return m;
}

std::vector<RouteInfo> Router::routes() const {
  std::vector<RouteInfo> out;
  out.reserve(routes_.size());
  for (const auto& r : routes_) out.push_back(r.info);
  return out;
}

}  // namespace grasplab::server
