"""Hand-eye calibration: every OpenCV method, a bundle-adjustment refinement with a robot-pose
prior, measured residuals and diagnostics that name the classic failures."""
