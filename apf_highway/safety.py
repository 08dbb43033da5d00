"""Safety metrics in nuPlan's spirit: time to collision along the projected paths, and whose fault
a collision is. Pure functions of vehicle states (position [m], heading [rad], velocity [m/s],
box length and width [m]); `metrics.MetricsRecorder` feeds them highway-env's ground truth.
"""

from __future__ import annotations

import numpy as np

TTC_HORIZON_S = 3.0
"""How far ahead the paths are projected [s] (nuPlan's time-to-collision horizon)."""
TTC_STEP_S = 0.1
"""Projection step [s]."""
TTC_OK_S = 0.95
"""nuPlan's least acceptable minimum time to collision [s] (`ttc_ok`)."""
MOVING_MPS = 0.05
"""Below this speed the ego counts as stopped: no TTC is taken, and it is not at fault [m/s]."""
STOPPED_MPS = 0.5
"""An ego slower than this when struck is not at fault [m/s]."""


def box_corners(position: np.ndarray, heading: np.ndarray, length: float, width: float
                ) -> np.ndarray:
    """Corners (..., 4, 2) [m] of boxes centred at position (..., 2) with heading (...)."""
    c, s = np.cos(heading)[..., None], np.sin(heading)[..., None]
    dx = np.array([1, 1, -1, -1]) * length / 2
    dy = np.array([1, -1, -1, 1]) * width / 2
    x = position[..., None, 0] + dx * c - dy * s
    y = position[..., None, 1] + dx * s + dy * c
    return np.stack([x, y], axis=-1)


def boxes_overlap(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Separating-axis test of convex quadrilaterals a, b (..., 4, 2): True where they overlap."""
    overlap = np.ones(np.broadcast_shapes(a.shape[:-2], b.shape[:-2]), dtype=bool)
    for box in (a, b):
        for k in range(2):  # a rectangle has two edge directions
            edge = box[..., k + 1, :] - box[..., k, :]
            axis = np.stack([-edge[..., 1], edge[..., 0]], axis=-1)[..., None, :]
            pa, pb = np.sum(a * axis, axis=-1), np.sum(b * axis, axis=-1)
            overlap &= (pa.max(-1) >= pb.min(-1)) & (pb.max(-1) >= pa.min(-1))
    return overlap


def projected_ttc(ego_p, ego_h, ego_v, others_p, others_h, others_v, length, width) -> float:
    """Time [s] until the ego's box first overlaps another's when every car keeps its velocity
    and heading, sampled every TTC_STEP_S up to TTC_HORIZON_S; inf when none does, when the ego
    is stopped, and for cars whose centre is behind the ego's (closing on the ego from behind is
    their time to collision, not the ego's). A box overlapping already at t = 0 gives 0."""
    ego_p, ego_v = np.asarray(ego_p, float), np.asarray(ego_v, float)
    others_p = np.asarray(others_p, float).reshape(-1, 2)
    others_v = np.asarray(others_v, float).reshape(-1, 2)
    others_h = np.asarray(others_h, float).reshape(-1)
    if np.hypot(*ego_v) < MOVING_MPS or not len(others_p):
        return np.inf
    r = others_p - ego_p
    reach = np.linalg.norm(others_v - ego_v, axis=1) * TTC_HORIZON_S + np.hypot(length, width)
    ahead = (r @ np.array([np.cos(ego_h), np.sin(ego_h)]) > 0) & (
        np.linalg.norm(r, axis=1) <= reach)  # only cars that can meet the ego in the horizon
    if not ahead.any():
        return np.inf
    others_p, others_v, others_h = others_p[ahead], others_v[ahead], others_h[ahead]
    t = np.arange(0.0, TTC_HORIZON_S + TTC_STEP_S / 2, TTC_STEP_S)
    ego_box = box_corners(ego_p + t[:, None] * ego_v, np.full(t.shape, ego_h), length, width)
    other_pos = others_p[None] + t[:, None, None] * others_v[None]  # (t, n, 2)
    other_box = box_corners(other_pos, np.broadcast_to(others_h, other_pos.shape[:2]), length,
                            width)
    hit = boxes_overlap(ego_box[:, None], other_box).any(axis=1)
    return float(t[np.argmax(hit)]) if hit.any() else np.inf


def at_fault(ego_p, ego_h, ego_v, other_p, other_v, lane_heading, length, width) -> bool:
    """Whether a collision counts against the ego. It does not when the ego was

    1. stopped (slower than STOPPED_MPS), or
    2. struck from behind: the other car's centre more than half a car length behind the ego's
       centre along the ego's heading, the other car faster along that heading, and the ego not
       reversing (into it); or
    3. struck from the front while backing off: the ego reversing, and the other car's centre
       more than half a car length ahead, coming back faster than the ego (a car rolling back
       into it); or
    4. struck from the side: the other car's centre more than half a car width to the side, and
       the other car closing sideways (across the lane, heading `lane_heading`) faster than the
       ego closes on it (a cut-in into the ego).

    Otherwise it does: the ego's front hit something, the ego reversed into a car, or the ego
    moved sideways into a car. The rule follows nuPlan's at-fault collision classes in spirit (no
    fault when stopped or rear-ended; lateral collisions blamed on the car that moved across)."""
    ego_v, other_v = np.asarray(ego_v, float), np.asarray(other_v, float)
    if np.hypot(*ego_v) < STOPPED_MPS:
        return False
    forward = np.array([np.cos(ego_h), np.sin(ego_h)])
    r = np.asarray(other_p, float) - np.asarray(ego_p, float)
    ego_along, other_along = ego_v @ forward, other_v @ forward
    if r @ forward < -length / 2 and other_along > ego_along and ego_along > -STOPPED_MPS:
        return False
    if r @ forward > length / 2 and ego_along < 0 and other_along < ego_along:
        return False
    across = np.array([-np.sin(lane_heading), np.cos(lane_heading)])
    r_d = r @ across
    if abs(r_d) > width / 2:
        towards = np.sign(r_d)  # from the ego to the other car, across the lane
        ego_closing = ego_v @ across * towards
        other_closing = -(other_v @ across) * towards
        if other_closing > ego_closing:
            return False
    return True
