"""Associator: global nearest neighbour between tracks and one scan of anonymous detections.

The assignment minimises the summed squared Mahalanobis distances over all
gated pairs at once (Blackman & Popoli 1999, section 6.4), so two targets
close together are not both given the same detection as greedy nearest
neighbour would. scipy's linear_sum_assignment (Jonker-Volgenant) solves it.
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import linear_sum_assignment

#: Cost of a pair outside the gate: never chosen over a real pair, discarded if chosen at all.
FORBIDDEN = 1e12


class GlobalNearestNeighbour:
    def __init__(self, threshold: float):
        self.threshold = threshold

    def associate(self, distance2: np.ndarray) -> list[tuple[int, int]]:
        """(track row, detection column) pairs from a tracks x detections matrix of squared distances."""
        if distance2.size == 0:
            return []
        cost = np.where(distance2 <= self.threshold, distance2, FORBIDDEN)
        rows, cols = linear_sum_assignment(cost)
        return [(int(r), int(c)) for r, c in zip(rows, cols) if cost[r, c] < FORBIDDEN]
