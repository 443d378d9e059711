# bench_load: the load test / streaming benchmark (same code as `grasplab
# loadtest`): S concurrent bots over the real server, prints the load table.
add_executable(bench_load bench_load.cpp)
target_link_libraries(bench_load PRIVATE grasplab_bots)
