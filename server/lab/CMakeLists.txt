# server/lab: the live lab — environment workers (server/live) bound to
# participant sessions (server/) behind the /ws WebSocket endpoint, and
# LabServer, the whole server in one object for tests, tools and bots.
add_library(grasplab_lab STATIC
  src/live_lab.cpp
  src/lab_server.cpp
)
target_include_directories(grasplab_lab PUBLIC include)
target_link_libraries(grasplab_lab
  PUBLIC grasplab_server grasplab_core
  PRIVATE grasplab_live grasplab_sim grasplab_trials grasplab_storage nlohmann_json::nlohmann_json Threads::Threads)
