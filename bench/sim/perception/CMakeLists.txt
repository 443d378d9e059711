# Frame pipeline benchmark of sim/perception (prints a table; not a test).
add_executable(bench_frame_pipeline bench_frame_pipeline.cpp)
target_include_directories(bench_frame_pipeline PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/../../../tests/sim/perception)
target_link_libraries(bench_frame_pipeline PRIVATE grasplab_sim_perception)
