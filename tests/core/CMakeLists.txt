grasplab_add_test(core_tests SOURCES point_cloud_test.cpp pose_truth_test.cpp LIBS grasplab_core
                  Eigen3::Eigen)
# The PCD codec checked against PCL itself; PCL is linked into this test only.
grasplab_add_test(core_pcd_tests SOURCES pcd_test.cpp LIBS grasplab_core grasplab_pcl)
