"""Localisation: FastSLAM 1.0 (Eq 3.30-3.33), occupancy grids and Hector-style scan matching (Eq 3.34-3.39);
ORB + PnP/RANSAC visual odometry with its failure signal (Eq 5.6-5.7, 5.15)."""
