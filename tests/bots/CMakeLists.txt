# bots_tests: URL rules, marker paths, what a bot sees in cloud frames and
# the grasps it plans from them; with the live lab in the build, a WebSocket
# session against the real server and a short crowd run in-process.
set(_bots_test_sources unit_test.cpp)
if(TARGET grasplab_lab)
  list(APPEND _bots_test_sources live_test.cpp)
endif()
grasplab_add_test(bots_tests
  SOURCES ${_bots_test_sources}
  LIBS grasplab_bots grasplab_live grasplab_server grasplab_storage nlohmann_json::nlohmann_json)
