"""Obstacle fields: four shapes, one formulation (docs/design.md, "The field model").

Every shape is an ellipse-normalised distance `eta(r) >= 0`, `eta = 1` on the field boundary,
with `r = p_ego - p_obs` in the lane frame [m]. All shapes share the repulsive potential

    U = k_rep (1/eta - 1)^2  for eta < 1, else 0,     F = -dU/dp_ego = k_rep phi(eta) grad eta,
    phi(eta) = 2 (1/eta - 1) / eta^2                   (the repulsion intensity, dimensionless).

Shapes differ only in their geometry: a centred ellipse (circle when a = b) or a focal ellipse
with the obstacle at a focus, its long piece along a reference velocity. Every function works on
arrays of obstacles at once; leading dimensions broadcast (several ego positions x obstacles).

`step.obstacle_terms` is the same maths compiled (numba) as a loop over obstacles, for the
controller's per-step use: numpy's per-call overhead would cost it ~100 us a step. The vectorised
functions here stay the definition (the paper's point robot, plots and videos use them; tests
assert that the two agree).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from apf_highway.params import FieldParams
from apf_highway.step import (
    CENTRED_AXIS_MIN_SPEED_MPS,
    FOCAL_AXIS_MIN_SPEED_MPS,
    SHAPE_NAMES,
    TINY_M,
)

SHAPES = SHAPE_NAMES
SHAPE_CODES = {name: code for code, name in enumerate(SHAPES)}  # shape as the kernels take it


@dataclass(frozen=True)
class Geometry:
    """Field geometry per obstacle, lane frame. Arrays of shape (n,) or (n, 2).

    axis: unit vector of the major axis.
    a, b: semi-axes [m]. focal: the obstacle sits at a focus (else at the centre).
    """

    axis: np.ndarray
    a: np.ndarray
    b: np.ndarray
    focal: bool

    @property
    def eccentricity(self) -> np.ndarray:
        """e = sqrt(1 - b^2/a^2) (focal) or 0 (centred: the obstacle is at the centre)."""
        if not self.focal:
            return np.zeros_like(self.a)
        return np.sqrt(np.clip(1.0 - (self.b / self.a) ** 2, 0.0, 1.0))


def speed_poly(speed_mps: np.ndarray, params: FieldParams) -> np.ndarray:
    """poly(v) = c1 v + c2 v^2 [m], the speed-dependent part of the focal major axis."""
    return params.poly_c1_s * speed_mps + params.poly_c2_s2pm * speed_mps**2


def geometry(shape: str, v_obs: np.ndarray, v_ego: np.ndarray, params: FieldParams) -> Geometry:
    """Field geometry of each obstacle for `shape`.

    v_obs: (n, 2) obstacle velocities, v_ego: (2,) ego velocity, lane frame [m/s].
    focal shapes: a = d_safe + K_v poly(|v|) with v = v_obs (focal-obstacle) or
    v_rel = v_obs - v_ego (focal-relative). Near |v| = 0 the axis direction is undefined, so the
    part of a above b fades in with sigma = |v|^2 / (|v|^2 + v_fade^2):
    a = b + (d_safe - b + K_v poly(|v|)) sigma. At |v| = 0 the field is a circle of radius b
    (e = 0, so the direction no longer matters; e grows linearly in |v|); for |v| >> v_fade,
    a = d_safe + K_v poly(|v|).
    """
    v_obs = np.asarray(v_obs, dtype=float).reshape(-1, 2)
    n = v_obs.shape[0]
    if shape in ("circular", "centred-ellipse"):
        if shape == "circular":
            a = b = np.full(n, params.rho0_m)
        else:
            a, b = np.full(n, params.centred_a_m), np.full(n, params.centred_b_m)
        speed = np.linalg.norm(v_obs, axis=1, keepdims=True)
        axis = np.where(speed > CENTRED_AXIS_MIN_SPEED_MPS,
                        v_obs / np.maximum(speed, CENTRED_AXIS_MIN_SPEED_MPS), [1.0, 0.0])
        return Geometry(axis=axis, a=a, b=b, focal=False)
    if shape == "focal-obstacle":
        v = v_obs
    elif shape == "focal-relative":
        v = v_obs - np.asarray(v_ego, dtype=float).reshape(1, 2)
    else:
        raise ValueError(f"unknown shape {shape!r}; valid: {', '.join(SHAPES)}")
    speed = np.linalg.norm(v, axis=1)
    fade = speed**2 / (speed**2 + params.v_fade_mps**2)
    b = params.b_m
    a = b + (params.d_safe_m - b + params.kv * speed_poly(speed, params)) * fade
    axis = np.where(speed[:, None] > FOCAL_AXIS_MIN_SPEED_MPS,
                    v / np.maximum(speed, FOCAL_AXIS_MIN_SPEED_MPS)[:, None], [1.0, 0.0])
    return Geometry(axis=axis, a=a, b=np.full(n, b), focal=True)


def shape_eta(r: np.ndarray, geo: Geometry) -> tuple[np.ndarray, np.ndarray]:
    """Ellipse-normalised distance and its gradient d eta / d r [1/m]. r: (..., n, 2) [m].

    centred: eta = sqrt((r.u/a)^2 + (r.n/b)^2).
    focal:   eta = (|r| - e r.u) / p with p = b^2/a (polar form of the ellipse about its focus).
    """
    r = np.asarray(r, dtype=float)
    if geo.focal:
        dist = np.linalg.norm(r, axis=-1)
        e = geo.eccentricity
        p = geo.b**2 / geo.a
        eta = (dist - e * np.sum(r * geo.axis, axis=-1)) / p
        r_hat = r / np.maximum(dist, TINY_M)[..., None]
        grad = (r_hat - (e[..., None] * geo.axis)) / p[..., None]
        return eta, grad
    u = geo.axis
    n = np.stack([-u[..., 1], u[..., 0]], axis=-1)
    qu = np.sum(r * u, axis=-1) / geo.a
    qn = np.sum(r * n, axis=-1) / geo.b
    eta = np.hypot(qu, qn)
    safe = np.maximum(eta, TINY_M)[..., None]
    grad = ((qu / geo.a)[..., None] * u + (qn / geo.b)[..., None] * n) / safe
    return eta, grad


def footprint_gap(r: np.ndarray, params: FieldParams) -> tuple[np.ndarray, np.ndarray]:
    """Centre offset -> bumper-to-bumper gap vector, per lane-frame axis (s, d).

    Both cars are `length_m` x `width_m` boxes aligned with the lane, so the gap along each axis is
    |r_k| minus the sum of the two half-extents (one full length, one full width), kept >= 0 and
    signed like r_k. Returns the gap and d gap / d r (diagonal: 1 where there is a gap, else 0).
    """
    r = np.asarray(r, dtype=float)
    extent = np.array([params.length_m, params.width_m])
    excess = np.abs(r) - extent
    gap = np.sign(r) * np.maximum(excess, 0.0)
    return gap, (excess > 0).astype(float)


def buffer_eta(gap: np.ndarray, ego_speed_mps: float, params: FieldParams
               ) -> tuple[np.ndarray, np.ndarray] | None:
    """The minimum buffer: a lane-aligned centred ellipse on the gap vector, or None if off.

    Semi-axes: buffer_s_m + buffer_headway_s * ego speed along s, buffer_d_m across.
    """
    if params.buffer_s_m <= 0 or params.buffer_d_m <= 0:
        return None
    a = params.buffer_s_m + params.buffer_headway_s * max(float(ego_speed_mps), 0.0)
    scale = np.array([a, params.buffer_d_m])
    q = gap / scale
    eta = np.linalg.norm(q, axis=-1)
    grad = q / scale / np.maximum(eta, TINY_M)[..., None]
    return eta, grad


def obstacle_eta(r: np.ndarray, geo: Geometry, ego_speed_mps: float, params: FieldParams
                 ) -> tuple[np.ndarray, np.ndarray]:
    """eta and d eta / d p_ego of the full obstacle field: the shape on the footprint gap, joined
    (pointwise min) with the minimum buffer, clamped at `eta_min` so contact stays finite."""
    gap, jac = footprint_gap(r, params)
    eta, grad = shape_eta(gap, geo)
    buf = buffer_eta(gap, ego_speed_mps, params)
    if buf is not None:
        use_buf = buf[0] < eta
        eta = np.where(use_buf, buf[0], eta)
        grad = np.where(use_buf[..., None], buf[1], grad)
    return np.maximum(eta, params.eta_min), grad * jac


def repulsion_intensity(eta: np.ndarray) -> np.ndarray:
    """phi(eta) = -(1/k_rep) dU/d eta = 2 (1/eta - 1) / eta^2 inside the field, 0 outside [-]."""
    eta = np.asarray(eta, dtype=float)
    inside = eta < 1.0
    safe = np.where(inside, eta, 1.0)
    return np.where(inside, 2.0 * (1.0 / safe - 1.0) / safe**2, 0.0)


def repulsive_potential(eta: np.ndarray, k_rep: float) -> np.ndarray:
    """U = k_rep (1/eta - 1)^2 inside the field (eta < 1), else 0."""
    eta = np.asarray(eta, dtype=float)
    inside = eta < 1.0
    safe = np.where(inside, eta, 1.0)
    return np.where(inside, k_rep * (1.0 / safe - 1.0) ** 2, 0.0)


def repulsive_force(eta: np.ndarray, grad: np.ndarray, k_rep: float) -> np.ndarray:
    """F = -dU/dp_ego = k_rep phi(eta) grad eta, per obstacle. grad: (..., 2) [1/m]."""
    return (k_rep * repulsion_intensity(eta))[..., None] * grad


def boundary(geo: Geometry, index: int, points: int = 360) -> np.ndarray:
    """Offsets [m] from obstacle `index` to its field boundary (eta = 1), (points, 2), for drawing.

    focal: rho(theta) = p / (1 - e cos theta) about the focus; centred: a cos t u + b sin t n.
    """
    theta = np.linspace(0.0, 2 * np.pi, points)
    u = geo.axis[index]
    n = np.array([-u[1], u[0]])
    a, b = geo.a[index], geo.b[index]
    if geo.focal:
        rho = (b**2 / a) / (1.0 - geo.eccentricity[index] * np.cos(theta))
        return rho[:, None] * (np.cos(theta)[:, None] * u + np.sin(theta)[:, None] * n)
    return a * np.cos(theta)[:, None] * u + b * np.sin(theta)[:, None] * n
