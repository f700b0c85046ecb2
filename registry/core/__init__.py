"""Pure numeric code: frames & SE(3), rotations, camera model, targets, solvers, diagnostics.

No IO here (no files, DB, clock, environment, network): callers pass arrays, ``now`` and ``rng``.
"""
