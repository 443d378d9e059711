# Benchmarks of learning/ (programs that print figures).
add_executable(bench_registration bench_registration.cpp)
target_link_libraries(bench_registration PRIVATE grasplab_learning)
add_executable(bench_recognition bench_recognition.cpp)
target_link_libraries(bench_recognition PRIVATE grasplab_learning grasplab_storage)
