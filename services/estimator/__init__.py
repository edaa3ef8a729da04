"""Estimator: the paper's Kalman filter on the object's motion (section 3, eq. 9-22), delay-aware.

The pure algorithm lives here (``ObjectTracker``); ``node.py`` binds it to the bus.
"""

from .config import TrackerConfig
from .tracker import ObjectTracker, TrackCounters, TrackEstimate, UpdateResult

__all__ = ["ObjectTracker", "TrackCounters", "TrackEstimate", "TrackerConfig", "UpdateResult"]
