// Replaced as the storage sources land.
