"""The paper's path statistics on any set of 2-D trajectories (simulated, logged or field data).

Imports no simulator: numpy, scipy and (for figures) matplotlib only. Modules:

- :mod:`pathstats.tracks`: the ``id, t, x, y`` CSV format, reading with one-line errors, writing
  atomically;
- :mod:`pathstats.paths`: smoothing splines (F = 0.85), arc-length resampling, the mean path and
  its one-standard-deviation ellipses;
- :mod:`pathstats.pairs`: leader-follower pairs, classes C1-C4, groups G1 / G2 and the three
  correlations of the paper's Sec. 3.3;
- :mod:`pathstats.emergence`: the Kolmogorov-Smirnov test of emergence times against a Poisson
  process, P(0), P(1), P(>= 2) per 1 s window, the sampled rate over a sliding window;
- :mod:`pathstats.report`: everything above as one JSON-ready summary;
- :mod:`pathstats.figures`: the paper-style figures (any map drawn by a caller's callback).
"""
