"""The check: frame and pose sources, capture, the fiducial check and its store, commissioning,
shifts and the scheduler, the calibration snapshot a check runs under, and the check's metrics.

Imports nothing of :mod:`monitor.daemon` or :mod:`monitor.demo` (import-linter enforces it).
"""
