// Router: the route table (method + pattern + access rule + handler) and
// matching of a request path to one route with its path parameters.
#pragma once

#include <functional>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "grasplab/server/http_types.hpp"
#include "grasplab/server/route_info.hpp"

namespace grasplab::server {

struct RequestContext;
using RouteHandler = std::function<HttpResponse(RequestContext&)>;

struct Route {
  RouteInfo info;
  RouteHandler handler;
  std::vector<std::string> segments;  // pattern split at '/'
};

struct RouteMatch {
  const Route* route = nullptr;
  std::map<std::string, std::string> params;
  bool method_mismatch = false;  // the path exists with other methods
  std::string allowed_methods;   // for 405 Allow
};

class Router {
 public:
  void add(std::string method, std::string pattern, Access access, std::string summary,
           RouteHandler handler);
  // HEAD matches GET routes. Exact segments win over parameters (routes are
  // tried in the order they were added; add specific ones first).
  RouteMatch match(const std::string& method, const std::string& path) const;
  std::vector<RouteInfo> routes() const;

 private:
  std::vector<Route> routes_;
};

}  // namespace grasplab::server
