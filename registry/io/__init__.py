"""File formats in and out: calibration interchange, robot pose files, datasets."""
