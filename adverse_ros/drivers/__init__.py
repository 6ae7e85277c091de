"""Drivers: the expert (ground truth) and the end-to-end networks (camera only)."""
