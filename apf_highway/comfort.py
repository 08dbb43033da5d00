"""Comfort in nuPlan's terms, from an ego trajectory sampled at a fixed period.

nuPlan's closed-loop comfort metric (`ego_is_comfortable`) asks six kinematic quantities to stay
within thresholds over a scenario. The thresholds are those of nuPlan's metric configuration
(the same values stand in the devkit's comfort metric builders and in navsim's PDM scorer):

| quantity | bound | constant |
|---|---|---|
| longitudinal acceleration | [-4.05, 2.40] m/s^2 | `MIN_LON_ACCEL_MPS2`, `MAX_LON_ACCEL_MPS2` |
| lateral acceleration | abs <= 4.89 m/s^2 | `MAX_ABS_LAT_ACCEL_MPS2` |
| yaw rate | abs <= 0.95 rad/s | `MAX_ABS_YAW_RATE_RADPS` |
| yaw acceleration | abs <= 1.93 rad/s^2 | `MAX_ABS_YAW_ACCEL_RADPS2` |
| longitudinal jerk | abs <= 4.13 m/s^3 | `MAX_ABS_LON_JERK_MPS3` |
| jerk vector magnitude | <= 8.37 m/s^3 | `MAX_ABS_JERK_MPS3` |

Derivatives come from a Savitzky-Golay filter (scipy.signal.savgol_filter, polynomial order 2,
as nuPlan's `approximate_derivatives`) over a window of about `WINDOW_S` seconds, so one step's
noise is not read as a jerk. Accelerations are taken in the ego's own frame (longitudinal along
its heading, lateral across it) from the world-frame velocity.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np
from scipy.signal import savgol_filter

MIN_LON_ACCEL_MPS2 = -4.05
MAX_LON_ACCEL_MPS2 = 2.40
MAX_ABS_LAT_ACCEL_MPS2 = 4.89
MAX_ABS_YAW_RATE_RADPS = 0.95
MAX_ABS_YAW_ACCEL_RADPS2 = 1.93
MAX_ABS_LON_JERK_MPS3 = 4.13
MAX_ABS_JERK_MPS3 = 8.37
WINDOW_S = 1.0
"""The Savitzky-Golay window [s] (rounded to an odd number of samples, at least 5)."""
POLY_ORDER = 2


@dataclass(frozen=True)
class Comfort:
    """Extremes of one trajectory and whether all are within nuPlan's bounds."""

    min_lon_accel_mps2: float
    max_lon_accel_mps2: float
    max_abs_lat_accel_mps2: float
    max_abs_yaw_rate_radps: float
    max_abs_yaw_accel_radps2: float
    max_abs_lon_jerk_mps3: float
    max_abs_jerk_mps3: float
    comfortable: bool

    def to_dict(self) -> dict:
        return asdict(self)


def window_samples(dt_s: float, n: int) -> int:
    """Odd window length of about WINDOW_S for period dt_s [s], at most n (0: too short)."""
    w = min(max(int(round(WINDOW_S / dt_s)), 5), n)
    if w % 2 == 0:
        w = w + 1 if w + 1 <= n else w - 1
    return w if w > POLY_ORDER else 0


def derivative(y: np.ndarray, dt_s: float, order: int = 1) -> np.ndarray:
    """The `order`-th time derivative of samples y (axis 0) at period dt_s [s], Savitzky-Golay
    smoothed (polynomial order 2, window ~WINDOW_S; mode 'interp' fits the ends)."""
    y = np.asarray(y, dtype=float)
    w = window_samples(dt_s, y.shape[0])
    if w == 0:
        return np.zeros_like(y)
    return savgol_filter(y, w, POLY_ORDER, deriv=order, delta=dt_s, axis=0, mode="interp")


BOUNDS = {
    "min_lon_accel_mps2": ("lon_accel", MIN_LON_ACCEL_MPS2, None),
    "max_lon_accel_mps2": ("lon_accel", None, MAX_LON_ACCEL_MPS2),
    "max_abs_lat_accel_mps2": ("lat_accel", -MAX_ABS_LAT_ACCEL_MPS2, MAX_ABS_LAT_ACCEL_MPS2),
    "max_abs_yaw_rate_radps": ("yaw_rate", -MAX_ABS_YAW_RATE_RADPS, MAX_ABS_YAW_RATE_RADPS),
    "max_abs_yaw_accel_radps2": ("yaw_accel", -MAX_ABS_YAW_ACCEL_RADPS2,
                                 MAX_ABS_YAW_ACCEL_RADPS2),
    "max_abs_lon_jerk_mps3": ("lon_jerk", -MAX_ABS_LON_JERK_MPS3, MAX_ABS_LON_JERK_MPS3),
    "max_abs_jerk_mps3": ("jerk", None, MAX_ABS_JERK_MPS3),
}
"""Each extreme of `Comfort`: the signal of `signals` it is taken from and its bounds (None for
none): the episode is comfortable when every sample of every signal lies within them."""


def signals(velocity: np.ndarray, heading: np.ndarray, dt_s: float) -> dict:
    """The per-sample signals nuPlan bounds, from world-frame velocity (n, 2) [m/s] and heading
    (n,) [rad] sampled every dt_s [s]: lon_accel, lat_accel [m/s^2] (in the ego's frame),
    yaw_rate [rad/s], yaw_accel [rad/s^2], lon_jerk and jerk (the jerk vector's magnitude)
    [m/s^3]."""
    velocity = np.asarray(velocity, dtype=float).reshape(-1, 2)
    heading = np.unwrap(np.asarray(heading, dtype=float))
    accel = derivative(velocity, dt_s)  # world frame [m/s^2]
    jerk = derivative(velocity, dt_s, order=2)
    c, s = np.cos(heading), np.sin(heading)
    lon = accel[:, 0] * c + accel[:, 1] * s
    return {"lon_accel": lon, "lat_accel": -accel[:, 0] * s + accel[:, 1] * c,
            "yaw_rate": derivative(heading, dt_s), "yaw_accel": derivative(heading, dt_s, order=2),
            "lon_jerk": derivative(lon, dt_s), "jerk": np.linalg.norm(jerk, axis=1)}


def breaches(series: dict, key: str) -> np.ndarray:
    """Where (a boolean per sample) the signal behind `Comfort` field `key` leaves its bounds."""
    name, lo, hi = BOUNDS[key]
    values = series[name]
    out = np.zeros(values.shape, dtype=bool)
    if lo is not None:
        out |= values < lo
    if hi is not None:
        out |= values > hi
    return out


def comfort(velocity: np.ndarray, heading: np.ndarray, dt_s: float) -> Comfort:
    """nuPlan comfort of a trajectory: world-frame velocity (n, 2) [m/s] and heading (n,) [rad]
    sampled every dt_s [s]."""
    series = signals(velocity, heading, dt_s)
    lon = series["lon_accel"]
    extremes = {
        "min_lon_accel_mps2": _ext(lon, np.min), "max_lon_accel_mps2": _ext(lon, np.max),
        "max_abs_lat_accel_mps2": _ext(np.abs(series["lat_accel"]), np.max),
        "max_abs_yaw_rate_radps": _ext(np.abs(series["yaw_rate"]), np.max),
        "max_abs_yaw_accel_radps2": _ext(np.abs(series["yaw_accel"]), np.max),
        "max_abs_lon_jerk_mps3": _ext(np.abs(series["lon_jerk"]), np.max),
        "max_abs_jerk_mps3": _ext(series["jerk"], np.max),
    }
    ok = not any(breaches(series, key).any() for key in BOUNDS)
    return Comfort(**extremes, comfortable=bool(ok))


def _ext(values: np.ndarray, fn) -> float:
    return float(fn(values)) if values.size else 0.0
