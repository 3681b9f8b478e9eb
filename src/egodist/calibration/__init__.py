"""Calibration path: RGB-D samples -> fit of Equation (1) -> camera profile."""
