# Benchmarks: programs that print figures (SPEC section 8); never pass/fail.
# Each module's benchmarks live in bench/<module>/.
add_subdirectory(sim)
if(GRASPLAB_WITH_STORAGE)
  add_subdirectory(storage)
endif()
if(GRASPLAB_WITH_LEARNING)
  add_subdirectory(learning)
endif()
if(GRASPLAB_WITH_SERVER)
  add_subdirectory(server)
endif()
