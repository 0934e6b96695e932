"""Engine glue: the only pymunk importers (world, obstacles, arbiters)."""
