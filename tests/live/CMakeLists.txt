# live tests: study rules, protocol, binary frames (pure), and the
# environment worker / session end to end with a real Environment (Bullet,
# OSMesa) and a real SQLite file in a temporary directory.
grasplab_add_test(live_tests
  SOURCES study_rules_test.cpp protocol_test.cpp binary_frames_test.cpp
          environment_worker_test.cpp rest_views_test.cpp stream_control_test.cpp
  LIBS grasplab_live grasplab_sim grasplab_sim_perception grasplab_storage
       nlohmann_json::nlohmann_json Eigen3::Eigen)
