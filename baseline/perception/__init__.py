"""Perception stages: RGB-D visual odometry, odometry fusion (Eqs. 6-7) and occupancy mapping."""
