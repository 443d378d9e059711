# Benchmarks of storage/ (programs that print figures).
