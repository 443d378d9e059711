// Replaced as the simulation sources land.
