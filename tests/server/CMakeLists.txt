# server tests: a real server on 127.0.0.1 port 0, a real SQLite file in a
# temp dir, a real HTTP client (HttpClient, bots/).
grasplab_add_test(server_tests
  SOURCES
    test_server.cpp
    unit_test.cpp
    http_test.cpp
    accounts_test.cpp
    authz_matrix_test.cpp
    studies_test.cpp
    crowd_test.cpp
    research_routes_test.cpp
    hashing_test.cpp
  LIBS grasplab_server grasplab_http_client grasplab_storage nlohmann_json::nlohmann_json OpenSSL::SSL OpenSSL::Crypto)
target_include_directories(server_tests PRIVATE ${PROJECT_SOURCE_DIR}/server/src)
