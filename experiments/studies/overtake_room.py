"""How much room each shape asks before an overtake into oncoming traffic: the smallest bumper
gap to an oncoming car at which `step.overtake_clear` lets the ego go, for a few closing speeds.

    python experiments/studies/overtake_room.py

The scene: the ego at 20 m/s (two-way-v0's speed limit, its passing speed) 15 m behind a car in
its lane at `SLOW_MPS`; the oncoming car at each of `ONCOMING_MPS`. Prints one row per shape:
the room [m] asked, and how much of it is the field's (the rest is the overtake's own travel).
"""

import numpy as np

from apf_highway import step
from apf_highway.fields import SHAPE_CODES, SHAPES
from apf_highway.params import Params

EGO_MPS, SLOW_MPS, GAP_M = 20.0, 12.0, 15.0
ONCOMING_MPS = (5.0, 15.0, 25.0)
GAPS_M = np.arange(0.0, 3000.0, 1.0)


def neighbours(oncoming_gap_m: float, oncoming_mps: float) -> step.Neighbours:
    """Lane 0 carries the oncoming car, lane 1 (home) the slow car ahead."""
    inf = np.inf
    return step.Neighbours(
        gap_front=np.array([inf, GAP_M]), v_front=np.array([inf, SLOW_MPS]),
        gap_rear=np.array([inf, inf]), v_rear=np.zeros(2),
        gap_oncoming=np.array([oncoming_gap_m, inf]), v_oncoming=np.array([-oncoming_mps, 0.0]))


def room_asked(shape: str, oncoming_mps: float, params: Params | None = None) -> float:
    """The smallest gap [m] to the oncoming car at which the overtake is clear."""
    params = params or Params()
    fp, cp = params.field.record[0], params.controller.record[0]
    for gap in GAPS_M:
        if step.overtake_clear(neighbours(gap, oncoming_mps), 1, 0, EGO_MPS, EGO_MPS, np.inf,
                               SHAPE_CODES[shape], fp, cp):
            return float(gap)
    return float("inf")


def main() -> None:
    kinematic = {v: room_asked("circular", v, Params().with_overrides(
        {"field.rho0_m": 1e-6, "field.buffer_s_m": 0.0})) for v in ONCOMING_MPS}
    print("| shape | " + " | ".join(f"oncoming {v:g} m/s: room m (field's)" for v in ONCOMING_MPS)
          + " |")
    print("|---" * (len(ONCOMING_MPS) + 1) + "|")
    for shape in SHAPES:
        cells = []
        for v in ONCOMING_MPS:
            room = room_asked(shape, v)
            cells.append(f"{room:.0f} ({room - kinematic[v]:.0f})")
        print(f"| {shape} | " + " | ".join(cells) + " |")
    print("| the overtake's own travel (no field) | " + " | ".join(
        f"{kinematic[v]:.0f}" for v in ONCOMING_MPS) + " |")


if __name__ == "__main__":
    main()
