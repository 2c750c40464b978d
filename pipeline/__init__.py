"""Batch stages over take arrays: frames, cleaning, orientation, smoothing, IK, DMP; the runner."""
