"""The running cell: cameras, robot pose sources, fiducial checks, metrics, the pick log, the
daemon, and the virtual cell."""
