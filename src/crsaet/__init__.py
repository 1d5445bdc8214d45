"""crs-aet: cooperative search for evasive targets by fixed-wing UAV swarms.

The library simulates the ground truth (fixed-wing UAVs on Dubins paths, evasive targets,
no-fly zones, failures, range-limited communication), keeps every UAV's own Bayesian maps,
and plans with CRS-AET (DG-Prediction, IMRAA, DC-RTO) and its baselines.
"""

from __future__ import annotations

__version__ = "0.2.0"
