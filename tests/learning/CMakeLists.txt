grasplab_add_test(learning_tests
  SOURCES
    registration_test.cpp
    metrics_test.cpp
    decision_tree_test.cpp
    model_builder_test.cpp
    grasp_learning_test.cpp
    recognition_test.cpp
    baseline_planner_test.cpp
    evaluation_test.cpp
    dataset_test.cpp
  LIBS grasplab_learning)
