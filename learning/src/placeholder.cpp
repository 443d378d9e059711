// Replaced as the learning sources land.
