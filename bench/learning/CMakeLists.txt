# Benchmarks of learning/ (programs that print figures).
