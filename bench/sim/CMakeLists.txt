# Benchmarks of sim/ (programs that print figures).
add_subdirectory(perception)
