# live: the live-session core (study rules, protocol messages and binary
# frames, the environment worker thread, sessions). Transport-independent:
# the WebSocket endpoint in server/ feeds it text and reads replies, events
# and frames. No Beast, PCL, Bullet or GL headers here.
add_library(grasplab_live STATIC
  src/study_rules.cpp
  src/protocol.cpp
  src/binary_frames.cpp
  src/environment_worker.cpp
  src/session.cpp
  src/rest_views.cpp
  src/stream_control.cpp
)
target_include_directories(grasplab_live PUBLIC include PRIVATE src)
target_link_libraries(grasplab_live
  PUBLIC grasplab_core grasplab_sim grasplab_storage nlohmann_json::nlohmann_json
  PRIVATE Eigen3::Eigen)
target_compile_options(grasplab_live PRIVATE -Wall -Wextra)
