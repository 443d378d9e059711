// What every HTTP route of the server declares: method, path pattern and the
// access rule that the server checks before the handler runs. The route
// table is the single place where authorization is decided (App::routes()
// lists it, the authorization-matrix test enumerates it).
#pragma once

#include <string>
#include <string_view>

namespace grasplab::server {

// Who may call a route. Roles are checked on the server for every request.
enum class Access {
  undeclared,     // no rule: never served (answered 500 "route has no access rule")
  public_,        // anyone, signed in or not
  authenticated,  // any signed-in account (participant, researcher, admin)
  participant,    // signed-in participants only (registered or anonymous)
  researcher,     // researchers and admins
  admin,          // admins only
};

std::string_view to_string(Access a);

struct RouteInfo {
  std::string method;   // "GET", "POST", "PATCH", "DELETE" (GET routes also answer HEAD)
  std::string pattern;  // "/api/studies/{id}/slots"; "{name}" = one segment,
                        // "{name...}" = the rest of the path
  Access access = Access::undeclared;
  std::string summary;  // one line for docs and /api/admin/routes
  // State-changing (POST/PUT/PATCH/DELETE): Origin check, plus the
  // X-CSRF-Token header when the request is signed in by cookie.
  bool state_changing() const {
    return method == "POST" || method == "PUT" || method == "PATCH" || method == "DELETE";
  }
};

}  // namespace grasplab::server
