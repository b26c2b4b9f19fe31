"""Closed loop: plants (kinematic, pybullet DIRECT), the mapping function and the executor."""
