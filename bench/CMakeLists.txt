# Benchmarks: programs that print figures (SPEC section 8); never pass/fail.
