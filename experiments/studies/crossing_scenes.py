"""Where the shapes differ on crossing traffic: the staged scenes of tests/test_crossing.py (and
a few more timings of the same cars; a wreck is a crashed car, standing), driven by every
shape; prints one Markdown row per scene with each shape's outcome: `hit` (a collision),
`yield` (slowed below 4 m/s) or `go`, and the lowest speed [m/s].

    python experiments/studies/crossing_scenes.py
"""

import sys

from apf_highway.episode import drive_staged
from apf_highway.fields import SHAPES

ROUNDABOUT_EGO = (("ser", "ses", 0), 125.0, 8.0)
RING_EGO = (("ex", "ee", 1), 0.0, 8.0)  # on the ring's inner lane, its exit two quarters on
EXIT_EGO = (("ee", "nx", 1), 2.0, 6.0)  # on the ring's inner lane, 15 m before its exit
JUNCTION_EGO = (("o0", "ir0", 0), 80.0, 8.0)
START_EGO = (("o0", "ir0", 0), 62.0, 10.0)  # about intersection-v0's own start
SCENES = [  # (name, env, ego, cars, env config, seconds)
    ("roundabout, clear entry", "roundabout-v0", ROUNDABOUT_EGO, [], {}, 8.0),
    *[(f"roundabout, ring car from ('we','sx',1) s={s:g} m at {v:g} m/s", "roundabout-v0",
       ROUNDABOUT_EGO, [(("we", "sx", 1), s, v, "exr")], {}, 8.0)
      for s, v in ((0.0, 12.0), (5.0, 14.0), (10.0, 10.0), (15.0, 12.0))],
    *[(f"roundabout, on the ring, a wreck in the {where} 10 m into ('ee','nx',{lane})",
       "roundabout-v0", RING_EGO, [(("ee", "nx", lane), 10.0, 0.0, None)], {}, 10.0)
      for where, lane in (("other lane", 0), ("ego's lane", 1))],
    ("roundabout, leaving the ring, a wreck 2.1 m across the exit road 10 m into ('nxs','nxr',0)",
     "roundabout-v0", EXIT_EGO, [(("nxs", "nxr", 0), 10.0, 0.0, None, 2.1)], {}, 18.0),
    *[(f"junction, {turn}, clear", "intersection-v0", JUNCTION_EGO, [], {"destination": d}, 10.0)
      for turn, d in (("left turn", "o1"), ("straight", "o2"))],
    *[(f"junction, {turn}, car from the right s={s:g} m at 10 m/s", "intersection-v0",
       JUNCTION_EGO, [(("o3", "ir3", 0), s, 10.0, "o1")], {"destination": d}, 10.0)
      for turn, d in (("left turn", "o1"), ("straight", "o2")) for s in (70.0, 75.0, 80.0)],
    *[(f"junction, straight, oncoming car turning left s={s:g} m at 9 m/s", "intersection-v0",
       JUNCTION_EGO, [(("o2", "ir2", 0), s, 9.0, "o3")], {"destination": "o2"}, 10.0)
      for s in (70.0, 75.0, 80.0)],
    *[(f"junction, left turn from the env's start, car from the left s={s:g} m at 8 m/s",
       "intersection-v0", START_EGO, [(("o1", "ir1", 0), s, 8.0, "o3")], {"destination": "o1"},
       15.0) for s in (56.0, 60.0, 64.0)],
]
YIELD_BELOW_MPS = 4.0


def main() -> int:
    print("| scene | " + " | ".join(SHAPES) + " |")
    print("|---|" + "---|" * len(SHAPES))
    for name, env_id, ego, cars, config, seconds in SCENES:
        cells = []
        for shape in SHAPES:
            crashed, lowest, _ = drive_staged(env_id, ego, cars, shape,
                                              {"duration": 20, **config}, seconds)
            word = "hit" if crashed else "yield" if lowest < YIELD_BELOW_MPS else "go"
            cells.append(f"{word} ({max(lowest, 0.0):.1f})")
        print(f"| {name} | " + " | ".join(cells) + " |", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
