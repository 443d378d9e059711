# Benchmarks: programs that print figures (SPEC section 8); never pass/fail.
# Each module's benchmarks live in bench/<module>/.
add_subdirectory(sim)
add_subdirectory(storage)
add_subdirectory(learning)
add_subdirectory(server)
