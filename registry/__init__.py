"""What a calibration is, how it is solved and verified, and how it is stored."""
