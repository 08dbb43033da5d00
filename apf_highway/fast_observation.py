"""highway-env's Kinematics observation, the same array without pandas.

`KinematicObservation.observe` builds a pandas DataFrame from one `to_dict()` per observed car,
and every `to_dict(origin)` computes the origin's own `to_dict()` again, lane offsets and
destination direction included. With the controller's config (`highway.controller_config`:
unnormalised, unclipped, sorted, 15 rows) that is about a third of a highway-v0 `env.step` on the
fast road. `FastKinematicObservation` picks the same cars with highway-env's own
`close_objects_to` and fills the same rows from the same vehicle properties, in the same float64
arithmetic, so the float32 array it returns is bit for bit highway-env's (checked by
`apf_highway/tools/check_fast_road.py`, which compares every observation).

Only the configuration the controller uses is answered here: with normalisation, clipping, a
shuffled order or intentions observed, highway-env's own `observe` answers. Rows of static road
objects (merge-v0's obstacle) come from their own `to_dict`, as highway-env's do.
"""

from __future__ import annotations

import numpy as np
from highway_env.envs.common.observation import KinematicObservation
from highway_env.vehicle.kinematics import Vehicle

RELATIVE = ("x", "y", "vx", "vy")
"""The features `to_dict(origin)` gives relative to the observer."""


class FastKinematicObservation(KinematicObservation):
    """`KinematicObservation` whose `observe` skips pandas (see the module docstring)."""

    def observe(self) -> np.ndarray:
        if not self._answered_here():
            return super().observe()
        ego = self.observer_vehicle
        origin = _features(ego)
        rows = [[origin[f] for f in self.features]]
        close = self.env.road.close_objects_to(
            ego, self.env.PERCEPTION_DISTANCE, count=self.vehicles_count - 1,
            see_behind=self.see_behind, sort=True, vehicles_only=not self.include_obstacles)
        if close:
            for other in close[-self.vehicles_count + 1:]:
                d = _features(other) if isinstance(other, Vehicle) else other.to_dict(
                    observe_intentions=False)
                if self.absolute:
                    rows.append([d[f] for f in self.features])
                else:
                    rows.append([d[f] - origin[f] if f in RELATIVE else d[f]
                                 for f in self.features])
        obs = np.zeros((self.vehicles_count, len(self.features)))
        obs[:len(rows)] = rows
        return obs.astype(self.space().dtype)

    def _answered_here(self) -> bool:
        return (bool(self.env.road) and self.vehicles_count >= 2 and not self.normalize
                and self.order == "sorted" and not self.observe_intentions
                and set(self.features) <= set(_FEATURES))


_FEATURES = ("presence", "x", "y", "vx", "vy", "heading", "cos_h", "sin_h")


def _features(vehicle: Vehicle) -> dict:
    """The entries of `Vehicle.to_dict()` the fast path answers, from the same properties."""
    position, velocity, direction = vehicle.position, vehicle.velocity, vehicle.direction
    return {"presence": 1, "x": position[0], "y": position[1], "vx": velocity[0],
            "vy": velocity[1], "heading": vehicle.heading, "cos_h": direction[0],
            "sin_h": direction[1]}


def accelerate(observation):
    """The same observation as a `FastKinematicObservation` (its class swapped, its settings
    untouched), each agent's of a multi-agent observation too; an observation of any other
    class is left as it is."""
    for agent in getattr(observation, "agents_observation_types", ()):
        accelerate(agent)
    if type(observation) is KinematicObservation:
        observation.__class__ = FastKinematicObservation
    return observation
