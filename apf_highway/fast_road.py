"""A faster highway-env road that computes exactly what highway-env's own computes.

Most of an `env.step` is highway-env's own traffic: every IDM vehicle asks for its neighbours in
its lane and the next ones (`Road.neighbour_vehicles`), which converts every vehicle's position
into lane coordinates (about 3,500 conversions a step on highway-v0), and every pair of vehicles
is checked for a collision. Two changes, both leaving highway-env's results bit for bit as they
were:

1. **Lane coordinates once per lane and act phase.** Vehicles only decide in `Road.act`; they
   move in `Road.step`. While they decide, positions do not change, so the lane coordinates and
   the on-lane test of every vehicle in a lane are the same for every question about that lane:
   `FastRoad` computes them once per lane (with highway-env's own `local_coordinates` and
   `on_lane`), and answers `neighbour_vehicles` from those arrays with highway-env's rule and
   tie-breaking (the nearest ahead, the last of equals in the road's order; the nearest behind,
   the first of equals). Outside the act phase, and with `neighbour_vehicles_connected_lanes`,
   highway-env's own method answers.
2. **A distance prefilter before the collision checks.** highway-env's `handle_collisions` first
   tests the centres' distance against the two half-diagonals plus the distance covered in a
   step and returns at once when it is larger. `FastRoad.step` computes those distances for all
   pairs in one numpy call and skips the pairs farther apart than that bound plus a margin
   (`PREFILTER_MARGIN_M`, so a rounding difference between the vectorised and the scalar
   distance can never skip a pair highway-env would check); every other pair goes through
   highway-env's own `handle_collisions`, in highway-env's order.

Verified on the highway-env releases in `VERIFIED_VERSIONS`; `apf_highway/tools/check_fast_road.py`
compares every vehicle's state at every step with the stock road.
"""

from __future__ import annotations

import bisect
import math

import numpy as np
from highway_env.road.regulation import RegulatedRoad
from highway_env.road.road import Road
from highway_env.vehicle.objects import Landmark

VERIFIED_VERSIONS = ("1.12.1",)
"""highway-env releases whose Road.act, Road.step, neighbour_vehicles and handle_collisions this
was checked against."""
PREFILTER_MARGIN_M = 1e-6
"""Pairs this much nearer than highway-env's own early-return distance are still checked [m]."""
ON_LANE_MARGIN_M = 1.0
"""The margin highway-env's neighbour search gives `on_lane` [m]."""


class FastRoad(Road):
    """highway-env's Road with the neighbour search answered from per-lane arrays while vehicles
    act, and a vectorised collision prefilter while they move (see the module docstring)."""

    _lanes_now: dict | None = None  # lane -> `_lane_table`, during an act phase only

    def act(self) -> None:
        self._lanes_now = {}
        try:
            super().act()
        finally:
            self._lanes_now = None

    def neighbour_vehicles(self, vehicle, lane_index=None):
        lane_index = lane_index or vehicle.lane_index
        if self._lanes_now is None or self.neighbour_vehicles_connected_lanes or not lane_index:
            return super().neighbour_vehicles(vehicle, lane_index)
        lane = self.network.get_lane(lane_index)
        keys, entries = self._lane_table(lane)
        s = lane.local_coordinates(vehicle.position)[0]
        # Ahead: the smallest s_v >= s; of equals, the last in the road's order.
        v_front = None
        k = bisect.bisect_left(keys, (s, -1))
        while k < len(keys):
            run_end = bisect.bisect_right(keys, (keys[k][0], math.inf))
            picked = [entries[j] for j in range(run_end - 1, k - 1, -1)
                      if entries[j] is not vehicle]
            if picked:
                v_front = picked[0]
                break
            k = run_end
        # Behind: the largest s_v < s; of equals, the first in the road's order.
        v_rear = None
        k = bisect.bisect_left(keys, (s, -1)) - 1
        if k >= 0:
            run_start = bisect.bisect_left(keys, (keys[k][0], -1))
            v_rear = entries[run_start]
        return v_front, v_rear

    def _lane_table(self, lane) -> tuple:
        """The road's entries on `lane` (highway-env's on_lane with its margin), sorted by their
        s on the lane and then by their place in the road's order: (keys (s, place), entries).
        Built once per act phase."""
        table = self._lanes_now.get(id(lane))
        if table is None:
            on_lane = []
            road = [v for v in self.vehicles + self.objects if not isinstance(v, Landmark)]
            for place, v in enumerate(road):
                s_v, lat_v = lane.local_coordinates(v.position)
                if lane.on_lane(v.position, s_v, lat_v, margin=ON_LANE_MARGIN_M):
                    on_lane.append(((s_v, place), v))
            on_lane.sort(key=lambda item: item[0])
            table = self._lanes_now[id(lane)] = ([k for k, _ in on_lane],
                                                  [v for _, v in on_lane])
        return table

    def step(self, dt: float) -> None:
        for vehicle in self.vehicles:
            vehicle.step(dt)
        n = len(self.vehicles)
        near = np.zeros((n, n), dtype=bool)
        if n > 1:
            position = np.array([v.position for v in self.vehicles], dtype=float)
            reach = np.array([v.diagonal / 2 for v in self.vehicles])
            travel = np.array([v.speed * dt for v in self.vehicles])
            distance = np.linalg.norm(position[:, None, :] - position[None, :, :], axis=-1)
            near = distance <= reach[:, None] + reach[None, :] + travel[:, None] + (
                PREFILTER_MARGIN_M)
        for i, vehicle in enumerate(self.vehicles):
            for j in np.flatnonzero(near[i, i + 1:]) + i + 1:
                vehicle.handle_collisions(self.vehicles[j], dt)
            for other in self.objects:
                vehicle.handle_collisions(other, dt)


class FastRegulatedRoad(RegulatedRoad, FastRoad):
    """intersection-v0's `RegulatedRoad` (right of way by lane priority, yielding) on the fast
    road: its `step` enforces the road rules, then `FastRoad.step` moves the vehicles."""


FAST_CLASSES = {Road: FastRoad, RegulatedRoad: FastRegulatedRoad}
"""highway-env road classes -> their fast form."""


def accelerate(road: Road) -> Road:
    """The same road as a `FastRoad` (its class swapped; its state untouched); a road of any
    other class is left as it is."""
    fast = FAST_CLASSES.get(type(road))
    if fast is not None:
        road.__class__ = fast
    return road
