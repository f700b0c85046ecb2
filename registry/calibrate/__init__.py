"""Calibration runs: from files on disk (images, poses) to a solution and a registrable artefact.

The numeric work is in :mod:`registry.core`; this package reads the inputs, detects in parallel,
hashes the dataset for lineage, and builds the artefact with its measured residuals.
"""
