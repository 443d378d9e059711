# bots: scripted participants, crowd runs and the load test. A bot speaks
# only the public HTTP + WebSocket protocol: it uses live's protocol
# constants and binary frame decoders (no environment worker, no simulator
# objects), the server's HttpClient, and the learning core's geometric
# planner on the clouds it receives. Beast is included in ws_client.cpp and
# http_client.cpp only (separate compilation: the implementation comes from
# grasplab_server).

# The HTTP/1.1 client (plain or TLS) of the bots, the server tests and the
# HTTP benchmark: its own small library, so those need no simulator.
add_library(grasplab_http_client STATIC src/http_client.cpp)
target_include_directories(grasplab_http_client PUBLIC include)
target_compile_definitions(grasplab_http_client PRIVATE
  BOOST_ASIO_SEPARATE_COMPILATION BOOST_BEAST_SEPARATE_COMPILATION BOOST_ASIO_NO_DEPRECATED)
target_link_libraries(grasplab_http_client
  PUBLIC grasplab_core
  PRIVATE grasplab_server Boost::boost OpenSSL::SSL OpenSSL::Crypto Threads::Threads)
target_compile_options(grasplab_http_client PRIVATE -Wall -Wextra)

add_library(grasplab_bots STATIC
  src/endpoint.cpp
  src/ws_client.cpp
  src/lab_api.cpp
  src/motion.cpp
  src/bot.cpp
  src/crowd.cpp
  src/load.cpp
  src/cli.cpp
)
target_include_directories(grasplab_bots PUBLIC include PRIVATE src)
target_compile_definitions(grasplab_bots PRIVATE
  BOOST_ASIO_SEPARATE_COMPILATION BOOST_BEAST_SEPARATE_COMPILATION BOOST_ASIO_NO_DEPRECATED)
target_link_libraries(grasplab_bots
  PUBLIC grasplab_core grasplab_live nlohmann_json::nlohmann_json Eigen3::Eigen
  PRIVATE grasplab_http_client grasplab_server grasplab_learning Boost::boost Threads::Threads)
target_compile_options(grasplab_bots PRIVATE -Wall -Wextra)

# The bare render + encode loop of the streaming benchmark (the one piece
# that uses the simulator directly: it is the yardstick, not a participant).
add_library(grasplab_bots_baseline STATIC src/render_baseline.cpp)
target_include_directories(grasplab_bots_baseline PUBLIC include)
target_link_libraries(grasplab_bots_baseline PRIVATE grasplab_sim Threads::Threads)
target_compile_options(grasplab_bots_baseline PRIVATE -Wall -Wextra)
target_link_libraries(grasplab_bots PRIVATE grasplab_bots_baseline)

# In-process lab servers for `grasplab crowd --db`, the load test and the
# tests, when the live lab (server/lab) is part of the build.
if(TARGET grasplab_lab)
  target_sources(grasplab_bots PRIVATE src/lab_host.cpp)
  target_link_libraries(grasplab_bots PUBLIC grasplab_lab)
  target_compile_definitions(grasplab_bots PUBLIC GRASPLAB_BOTS_WITH_LAB=1)
endif()
