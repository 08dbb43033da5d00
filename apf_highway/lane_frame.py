"""World <-> lane frame: `s` along a lane, `d` across it (highway-env's y grows to the right).

Works with any highway-env lane object through its `local_coordinates` and `heading_at`; straight
lanes take a vectorised fast path. No highway_env import: lanes are duck-typed.
"""

from __future__ import annotations

import numpy as np


def to_lane_frame(lane, positions: np.ndarray, velocities: np.ndarray
                  ) -> tuple[np.ndarray, np.ndarray]:
    """World positions [m] and velocities [m/s], (n, 2) each -> lane-frame (s, d) and (vs, vd)."""
    positions = np.asarray(positions, dtype=float).reshape(-1, 2)
    velocities = np.asarray(velocities, dtype=float).reshape(-1, 2)
    if type(lane).__name__ == "StraightLane":
        t = np.asarray(lane.direction, dtype=float)
        n = np.asarray(lane.direction_lateral, dtype=float)
        delta = positions - np.asarray(lane.start, dtype=float)
        sd = np.stack([delta @ t, delta @ n], axis=1)
        return sd, np.stack([velocities @ t, velocities @ n], axis=1)
    sd = np.array([lane.local_coordinates(p) for p in positions], dtype=float).reshape(-1, 2)
    headings = np.array([lane.heading_at(s) for s in sd[:, 0]], dtype=float)
    c, s_ = np.cos(headings), np.sin(headings)
    vs = velocities[:, 0] * c + velocities[:, 1] * s_
    vd = -velocities[:, 0] * s_ + velocities[:, 1] * c
    return sd, np.stack([vs, vd], axis=1)
