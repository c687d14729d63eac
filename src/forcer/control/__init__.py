"""Control laws and trajectories: pure code, no simulator."""
