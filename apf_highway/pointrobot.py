"""2-D point-robot simulator for the paper's experiments. Pure numpy, no highway-env.

The robot follows a desired velocity: goal attraction (saturated at v_max) plus the sum of the
obstacles' APF forces F = k_rep phi(eta) grad eta from `fields` (the same library as the highway
controller). A first-order velocity loop with an acceleration limit tracks it, integrated with a
fixed time step. Obstacles are discs moving at constant velocity (or through waypoints).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from apf_highway import fields
from apf_highway.params import FieldParams


def point_goal_attraction(p: np.ndarray, goal: np.ndarray, gain: float, v_max: float) -> np.ndarray:
    """Desired velocity towards a goal point (conic far, quadratic near): gain (goal - p) [m/s],
    saturated at v_max [m/s]."""
    delta = np.asarray(goal, float) - np.asarray(p, float)
    v = gain * delta
    speed = float(np.linalg.norm(v))
    return v if speed <= v_max else v * (v_max / speed)


@dataclass(frozen=True)
class Obstacle:
    """A disc [m] at p0 [m], moving at v [m/s], or along waypoints at |v| when given."""

    p0: tuple[float, float]
    v: tuple[float, float] = (0.0, 0.0)
    radius: float = 0.5
    waypoints: tuple[tuple[float, float], ...] = ()

    def state(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """Position [m] and velocity [m/s] at time t [s]."""
        p0, v = np.array(self.p0, float), np.array(self.v, float)
        if not self.waypoints:
            return p0 + v * t, v
        speed = float(np.linalg.norm(v))
        path = [p0, *(np.array(w, float) for w in self.waypoints)]
        travelled = speed * t
        for a, b in zip(path[:-1], path[1:], strict=True):
            seg = float(np.linalg.norm(b - a))
            if travelled <= seg and seg > 0:
                direction = (b - a) / seg
                return a + direction * travelled, direction * speed
            travelled -= seg
        return path[-1], np.zeros(2)


@dataclass(frozen=True)
class Robot:
    """Point robot limits and controller gains."""

    v_max: float = 2.0  # [m/s]
    a_max: float = 3.0  # [m/s^2]
    k_goal: float = 1.0  # goal attraction [1/s]
    tau: float = 0.3  # velocity loop time constant [s]
    f_max: float = 6.0  # cap on the total repulsive velocity [m/s]
    dt: float = 0.05  # [s]
    t_max: float = 60.0  # [s]
    goal_tol: float = 0.3  # [m]


@dataclass
class Trajectory:
    """Time series of one run: t (k,), p (k, 2), v (k, 2), obstacle positions (k, n, 2)."""

    t: np.ndarray
    p: np.ndarray
    v: np.ndarray
    obstacles: np.ndarray
    obstacle_v: np.ndarray
    reached: bool
    collided: bool
    geometries: list = field(default_factory=list)


def simulate(start, goal, obstacles: list[Obstacle], shape: str, params: FieldParams,
             robot: Robot = Robot()) -> Trajectory:
    """Run the point robot from start to goal among obstacles with the field `shape`."""
    p = np.array(start, float)
    goal = np.array(goal, float)
    v = np.zeros(2)
    radii = np.array([o.radius for o in obstacles])
    ts, ps, vs, obs_p, obs_v, geos = [], [], [], [], [], []
    reached = collided = False
    t = 0.0
    while t <= robot.t_max:
        states = [o.state(t) for o in obstacles]
        op = np.array([s[0] for s in states]).reshape(-1, 2)
        ov = np.array([s[1] for s in states]).reshape(-1, 2)
        ts.append(t), ps.append(p.copy()), vs.append(v.copy()), obs_p.append(op)
        obs_v.append(ov)
        geo = fields.geometry(shape, ov, v, params)
        geos.append(geo)
        if len(obstacles) and np.any(np.linalg.norm(p - op, axis=1) < radii):
            collided = True
            break
        if np.linalg.norm(goal - p) < robot.goal_tol:
            reached = True
            break
        v_des = point_goal_attraction(p, goal, robot.k_goal, robot.v_max)
        if len(obstacles):
            # The field starts at each disc's rim: r is shortened by the radius along itself.
            r = p - op
            dist = np.linalg.norm(r, axis=1, keepdims=True)
            r_rim = r * (np.maximum(dist - radii[:, None], 1e-3) / np.maximum(dist, 1e-9))
            eta, grad = fields.shape_eta(r_rim, geo)
            eta = np.maximum(eta, params.eta_min)
            push = fields.repulsive_force(eta, grad, params.k_rep).sum(axis=0)
            norm = float(np.linalg.norm(push))
            if norm > robot.f_max:
                push *= robot.f_max / norm
            v_des = v_des + push
        speed = float(np.linalg.norm(v_des))
        if speed > robot.v_max:
            v_des *= robot.v_max / speed
        accel = (v_des - v) / robot.tau
        a_norm = float(np.linalg.norm(accel))
        if a_norm > robot.a_max:
            accel *= robot.a_max / a_norm
        v = v + accel * robot.dt
        p = p + v * robot.dt
        t += robot.dt
    return Trajectory(np.array(ts), np.array(ps), np.array(vs), np.array(obs_p),
                      np.array(obs_v), reached, collided, geos)


def path_metrics(traj: Trajectory, start, goal, radii: np.ndarray) -> dict:
    """Numbers the paper's figures lack: time, length, clearance, curvature, deviation."""
    p, v, dt = traj.p, traj.v, np.diff(traj.t).mean() if len(traj.t) > 1 else 1.0
    length = float(np.linalg.norm(np.diff(p, axis=0), axis=1).sum())
    if traj.obstacles.size:
        dists = np.linalg.norm(p[:, None, :] - traj.obstacles, axis=2) - radii[None, :]
        clearance = float(dists.min())
    else:
        clearance = float("inf")
    acc = np.gradient(v, dt, axis=0)
    speed = np.linalg.norm(v, axis=1)
    moving = speed > 0.2
    cross = np.abs(v[:, 0] * acc[:, 1] - v[:, 1] * acc[:, 0])
    curvature = np.where(moving, cross / np.maximum(speed, 1e-9) ** 3, 0.0)
    line = np.array(goal, float) - np.array(start, float)
    normal = np.array([-line[1], line[0]]) / np.linalg.norm(line)
    deviation = np.abs((p - np.array(start, float)) @ normal)
    return {
        "reached_goal": bool(traj.reached), "collided": bool(traj.collided),
        "time_to_goal_s": float(traj.t[-1]) if traj.reached else float("nan"),
        "path_length_m": length, "min_clearance_m": clearance,
        "max_abs_curvature_1pm": float(curvature.max()),
        "mean_abs_curvature_1pm": float(curvature[moving].mean()) if moving.any() else 0.0,
        "max_lateral_deviation_m": float(deviation.max()),
    }
