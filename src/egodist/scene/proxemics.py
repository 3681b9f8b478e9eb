"""Hall's proxemic zones (E. T. Hall, The Hidden Dimension, 1966), by distance on the floor."""

from __future__ import annotations

import numpy as np
from scipy.spatial.distance import cdist

# Upper bounds in metres (Hall's far phases: 18 in, 4 ft, 12 ft).
ZONES = (("intimate", 0.45), ("personal", 1.2), ("social", 3.6), ("public", float("inf")))


def hall_zone(distance_m: float) -> str:
    """'intimate' (< 0.45 m), 'personal' (0.45-1.2), 'social' (1.2-3.6) or 'public' (beyond)."""
    for name, upper in ZONES:
        if distance_m < upper:
            return name
    return "public"


def pairwise_distances(xy: np.ndarray) -> np.ndarray:
    """(N, N) floor distances between people (metres)."""
    xy = np.asarray(xy, dtype=float).reshape(-1, 2)
    return cdist(xy, xy)
