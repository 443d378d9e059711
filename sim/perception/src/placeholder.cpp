// Replaced as the perception sources land.
