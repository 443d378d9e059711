# server: HTTP + WebSocket (Boost.Beast/Asio), auth, studies and scheduling,
# scoring and feedback, the configuration of `grasplab serve`. The command
# line that starts it lives in cli/, above every library.
#
# Build cost: Asio/Beast are header-only; they are compiled once in
# src/asio_impl.cpp (separate compilation; the bots' HTTP and WebSocket
# clients use the same objects). Only src/http_server.cpp and
# src/ws_connection.cpp (the websocket stream) include Beast here; no Beast
# type is in a public header.
add_library(grasplab_server STATIC
  src/asio_impl.cpp
  src/http_server.cpp
  src/ws_connection.cpp
  src/http_types.cpp
  src/metrics.cpp
  src/security.cpp
  src/forwarded.cpp
  src/rate_limiter.cpp
  src/hash_pool.cpp
  src/router.cpp
  src/static_files.cpp
  src/json_util.cpp
  src/config.cpp
  src/environment_pool.cpp
  src/app.cpp
  src/app_accounts.cpp
  src/app_studies.cpp
  src/app_research.cpp
  src/app_objects.cpp
)
target_include_directories(grasplab_server PUBLIC include PRIVATE src)
target_compile_definitions(grasplab_server PRIVATE
  BOOST_ASIO_SEPARATE_COMPILATION BOOST_BEAST_SEPARATE_COMPILATION
  BOOST_ASIO_NO_DEPRECATED)
# sim/ and learning/ are wired into the binary (cli_sim, later the live
# sessions); the HTTP/accounts/studies library needs only core and storage,
# so its tests build without the heavy simulation and PCL code.
target_link_libraries(grasplab_server
  PUBLIC grasplab_core grasplab_storage
  PRIVATE nlohmann_json::nlohmann_json Boost::boost OpenSSL::SSL OpenSSL::Crypto
          PkgConfig::SODIUM Threads::Threads)
