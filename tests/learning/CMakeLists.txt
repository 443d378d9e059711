grasplab_add_test(learning_tests
  SOURCES
    registration_test.cpp
    metrics_test.cpp
    decision_tree_test.cpp
  LIBS grasplab_learning)
