"""Self-contained HTML calibration reports with plots, for acceptance documents."""
