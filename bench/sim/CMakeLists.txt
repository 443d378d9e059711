# Benchmarks of sim/ (programs that print figures).
