// Researcher-page routes (web issue): event log, demonstration media,
// learning runs, merge-pair labelling.
#include "app_impl.hpp"

namespace grasplab::server {

void register_research_routes(App::Impl&) {}

}  // namespace grasplab::server
