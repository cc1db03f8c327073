"""Localisation: FastSLAM 1.0 (Eq 3.30-3.33), occupancy grids and Hector-style scan matching (Eq 3.34-3.39)."""
