# Benchmarks of learning/ (programs that print figures).
add_executable(bench_registration bench_registration.cpp)
target_link_libraries(bench_registration PRIVATE grasplab_learning)
# bench_recognition reads simulated studies and needs trials for the objects'
# declared symmetries (the strict truth test)
if(GRASPLAB_WITH_SERVER AND "trials" IN_LIST GRASPLAB_PARTS)
  add_executable(bench_recognition bench_recognition.cpp)
  target_link_libraries(bench_recognition PRIVATE grasplab_learning grasplab_storage
                                                  grasplab_trials)
endif()
