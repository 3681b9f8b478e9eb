"""Outputs: JSON Lines and CSV writers, annotated images."""
