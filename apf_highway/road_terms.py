"""Road and goal terms shared by every shape (Wolf & Burdick 2008 style).

Lateral terms are expressed as a lateral-speed command [m/s] (the negative gradient of a quadratic
potential times a gain); the longitudinal goal term as an acceleration [m/s^2]. The highway terms
are compiled (numba) scalar functions, called inside the controller's compiled step; `params` is
`RoadParams.values`.
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def lane_attraction(d_m: float, d_ref_m: float, params) -> float:
    """Lateral speed towards the reference offset: -k_lane (d - d_ref) [m/s].

    The potential is U_lane = k_lane (d - d_ref)^2 / 2 per unit lateral speed gain.
    """
    return -params.k_lane * (d_m - d_ref_m)


@njit(cache=True)
def edge_barrier(d_m: float, d_min_m: float, d_max_m: float, half_width_m: float,
                 params) -> float:
    """Lateral speed pushing the car back inside [d_min, d_max] (the road's edges) [m/s].

    Zero while the car's side is more than `edge_margin_m` inside the edge, then linear in the
    intrusion with gain k_edge.
    """
    low = d_min_m + half_width_m + params.edge_margin_m
    high = d_max_m - half_width_m - params.edge_margin_m
    return params.k_edge * (max(low - d_m, 0.0) - max(d_m - high, 0.0))


@njit(cache=True)
def desired_speed(v_mps: float, v_des_mps: float, params) -> float:
    """Acceleration towards the desired speed: k_speed (v_des - v) [m/s^2]."""
    return params.k_speed * (v_des_mps - v_mps)


def point_goal_attraction(p: np.ndarray, goal: np.ndarray, gain: float, v_max: float) -> np.ndarray:
    """Desired velocity towards a goal point (conic far, quadratic near): gain (goal - p),
    saturated at v_max [m/s]. Used by the point-robot simulator."""
    delta = np.asarray(goal, float) - np.asarray(p, float)
    v = gain * delta
    speed = float(np.linalg.norm(v))
    return v if speed <= v_max else v * (v_max / speed)
