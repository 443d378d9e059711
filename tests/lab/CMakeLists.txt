# The live lab end to end: LabServer (App + Beast HTTP/WebSocket + workers)
# on loopback, real SQLite (and one session on a throwaway PostgreSQL
# cluster), real simulator; WebSocket clients in the test.
# object_routes_test.cpp: the object library routes (needs the lab's
# ObjectServices); libarchive and libpng (TESTS_PNG) build the uploads and
# read previews.
grasplab_add_test(lab_tests SERIAL
  SOURCES lab_test.cpp object_routes_test.cpp ws_test_client.cpp ../server/test_server.cpp
          ../storage/pg_test_cluster.cpp ../support/object_files.cpp
  LIBS grasplab_lab grasplab_live grasplab_server grasplab_http_client grasplab_sim grasplab_trials grasplab_storage
       nlohmann_json::nlohmann_json Boost::boost OpenSSL::SSL OpenSSL::Crypto PkgConfig::LIBPQ
       PkgConfig::LIBARCHIVE PkgConfig::TESTS_PNG)
target_compile_definitions(lab_tests PRIVATE
  BOOST_ASIO_SEPARATE_COMPILATION BOOST_BEAST_SEPARATE_COMPILATION BOOST_ASIO_NO_DEPRECATED)
# Crash recovery: the real `grasplab serve` in a child process, SIGKILLed
# mid-session and started again on the same SQLite file.
if(TARGET grasplab)
  grasplab_add_test(lab_crash_tests SERIAL
    SOURCES crash_recovery_test.cpp ws_test_client.cpp ../server/test_server.cpp
    LIBS grasplab_server grasplab_http_client grasplab_sim grasplab_storage
         nlohmann_json::nlohmann_json Boost::boost OpenSSL::SSL OpenSSL::Crypto)
  target_compile_definitions(lab_crash_tests PRIVATE
    BOOST_ASIO_SEPARATE_COMPILATION BOOST_BEAST_SEPARATE_COMPILATION BOOST_ASIO_NO_DEPRECATED)
  add_dependencies(lab_crash_tests grasplab)
endif()
