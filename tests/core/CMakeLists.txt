grasplab_add_test(core_tests SOURCES point_cloud_test.cpp LIBS grasplab_core)
# The PCD codec checked against PCL itself; PCL is linked into this test only.
grasplab_add_test(core_pcd_tests SOURCES pcd_test.cpp LIBS grasplab_core grasplab_pcl)
