# Benchmarks of server/ (programs that print figures).
add_executable(bench_http bench_http.cpp)
target_link_libraries(bench_http PRIVATE grasplab_server grasplab_http_client grasplab_storage Threads::Threads)
