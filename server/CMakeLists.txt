# server: HTTP + WebSocket (Boost.Beast/Asio), auth, studies and scheduling,
# scoring and feedback, wiring of the other modules, the `grasplab` binary.
add_library(grasplab_server STATIC
  src/cli_sim.cpp
)
target_include_directories(grasplab_server PUBLIC include PRIVATE src)
target_link_libraries(grasplab_server
  PUBLIC grasplab_core grasplab_sim grasplab_storage grasplab_learning
  PRIVATE nlohmann_json::nlohmann_json Threads::Threads)

add_executable(grasplab src/main.cpp)
target_link_libraries(grasplab PRIVATE grasplab_server)
