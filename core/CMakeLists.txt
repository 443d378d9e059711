# core: value types every module shares (Result, Pose, PointCloud and its
# blob format, Clock). No third-party headers in its public interface.
add_library(grasplab_core STATIC src/point_cloud.cpp src/pcd.cpp src/thread_name.cpp)
target_include_directories(grasplab_core PUBLIC include)
target_compile_features(grasplab_core PUBLIC cxx_std_20)
