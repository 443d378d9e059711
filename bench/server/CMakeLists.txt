# Benchmarks of server/ (programs that print figures).
