"""Populations: vehicles emerging as a Poisson process, each running the integrated strategy
with its own supervisor (the paper's Sec. 4.2), in truth mode (vectorised kinematic unicycles)
or vision mode (PyBullet rovers). Their trajectories go through :mod:`pathstats`."""
