# The live lab end to end: LabServer (App + Beast HTTP/WebSocket + workers)
# on loopback, real SQLite, real simulator; WebSocket clients in the test.
grasplab_add_test(lab_tests SERIAL
  SOURCES lab_test.cpp ws_test_client.cpp ../server/test_server.cpp
  LIBS grasplab_lab grasplab_live grasplab_server grasplab_sim grasplab_storage
       nlohmann_json::nlohmann_json Boost::boost OpenSSL::SSL OpenSSL::Crypto)
target_compile_definitions(lab_tests PRIVATE
  BOOST_ASIO_SEPARATE_COMPILATION BOOST_BEAST_SEPARATE_COMPILATION BOOST_ASIO_NO_DEPRECATED)
