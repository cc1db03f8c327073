"""Simulation: robot dynamics, sensors and world generators (pure numpy; no gymnasium, no files, no plotting)."""
