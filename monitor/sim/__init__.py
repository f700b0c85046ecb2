"""The virtual cell: geometrically exact rendering, a simulated robot, scheduled faults."""
