"""What happened before each collision of a bench: reruns every crashed episode of a bench
folder (or its episodes.csv) and classifies the seconds before the crash, from the simulator's
ground truth, in this order:

- `hit from behind`: the other car's centre is behind the ego's along the ego's heading;
- `ego lane change`: the ego's lane (highway-env's nearest lane) changed in the last `WINDOW_S`;
- `cut-in`: the other car's lane changed in that window and it ends in the ego's lane;
- `leader braking`: the other car was ahead in the ego's lane and slowed by more than
  `BRAKING_DROP_MPS` in the window;
- `other`.

Each crash is also marked
- `spawned unsafe` when, at the reset, the other car was already ahead in the ego's lane inside
  the ego's worst-case stopping distance: should it brake at highway-env's maximum
  (IDMVehicle.ACC_MAX, 6 m/s^2), braking at `EGO_BRAKE_MPS2` (the controller's b_max, 5) from
  the first step could not stop the ego behind it (`step.worst_case_need` above that).
  highway-env's dense spawns place cars 1-2 m apart, and an IDM car spawned that close to its
  own leader does brake at its maximum;
- `unavoidable by braking` when, braking at `BRAKE_LIMIT_MPS2` (6 m/s^2, the most any car on
  the road brakes) from the first step, the ego would still have hit the other car as that car
  actually drove (recorded); `braking undecided` when the recording, which ends at the crash,
  ends before that replay could tell (the replayed ego still moving, the gap still closing);
- `other crashed first` when the other car had crashed before it was hit (a pile-up).

On a multi-ego env (intersection-multi-agent-*) each crashed row is its ego's (`ego`), rerun
with every ego driven as the bench drove it (`multi_ego.MultiEgo`).

Prints one line per crash (seed, time, cause, at fault, speeds) and the count per controller.

    python -m apf_highway.tools.collision_causes BENCH_DIR|EPISODES.csv [--controllers a,b]
"""

import argparse
import sys
from collections import Counter, deque
from pathlib import Path

import numpy as np
from highway_env.vehicle.behavior import IDMVehicle

from apf_highway import multi_ego
from apf_highway.bench import spec_from_row
from apf_highway.compare import select_rows
from apf_highway.episode import drive, open_episode
from apf_highway.errors import UsageError
from apf_highway.hindsight import Recording, braked_into, constant_braking
from apf_highway.step import worst_case_need

WINDOW_S = 3.0
BRAKING_DROP_MPS = 2.0
EGO_BRAKE_MPS2 = 5.0
BRAKE_LIMIT_MPS2 = IDMVehicle.ACC_MAX


def crash_story(spec, ego: int = 0) -> dict | None:
    """Rerun one episode; at the first crash step of its `ego`-th controlled car, the cause
    (see the module docstring)."""
    env, driver = open_episode(spec)
    try:
        obs, _ = env.reset(seed=spec.seed)
        return drive_to_crash(env, obs, driver, ego)
    finally:
        env.close()


def drive_to_crash(env, obs, driver, ego: int = 0) -> dict | None:
    """Drive a reset env to its end (`episode.drive`); at the first crash of its `ego`-th
    controlled car, what happened in the last `WINDOW_S` (`_classify`); None when it had none."""
    core = env.unwrapped
    car = core.controlled_vehicles[ego]
    history: deque = deque(maxlen=int(WINDOW_S * core.config["policy_frequency"]) + 1)
    story: list[dict] = []
    recording = Recording()

    def on_frame(env, driver) -> None:
        recording(env)
        history.append({id(v): (tuple(v.lane_index), float(v.speed), bool(v.crashed))
                        for v in core.road.vehicles})
        if car.crashed and not story:
            story.append(_classify(core, car, history, recording))

    drive(env, driver, obs, on_frame)
    return story[0] if story else None


def _classify(core, ego, history, recording) -> dict:
    hit = [v for v in core.road.vehicles if v is not ego and getattr(v, "crashed", False)]
    story = {"t_s": float(core.time), "ego_speed_mps": float(ego.speed), "cause": "other",
             "other_speed_mps": float("nan"), "spawned_unsafe": False,
             "other_crashed_first": False, "unavoidable": False}
    if not hit:
        return story
    other = min(hit, key=lambda v: np.linalg.norm(v.position - ego.position))
    story["other_speed_mps"] = float(other.speed)
    story["spawned_unsafe"] = _spawned_unsafe(recording, ego, other)
    story["unavoidable"] = braked_into(recording, ego, other, constant_braking(BRAKE_LIMIT_MPS2))
    before = history[-2] if len(history) > 1 else {}
    story["other_crashed_first"] = id(other) in before and before[id(other)][2]
    heading = np.array([np.cos(ego.heading), np.sin(ego.heading)])
    ahead = float(np.dot(other.position - ego.position, heading))
    first = history[0]
    ego_lanes = {h[id(ego)][0] for h in history if id(ego) in h}
    other_lanes = [h[id(other)][0] for h in history if id(other) in h]
    if ahead < 0:
        story["cause"] = "hit from behind"
    elif len({lane[2] for lane in ego_lanes}) > 1:
        story["cause"] = "ego lane change"
    elif len({lane[2] for lane in other_lanes}) > 1 and other_lanes[-1] == tuple(ego.lane_index):
        story["cause"] = "cut-in"
    elif id(other) in first and first[id(other)][1] - other.speed > BRAKING_DROP_MPS:
        story["cause"] = "leader braking"
    return story


def _spawned_unsafe(recording, ego, other) -> bool:
    """At the reset, `other` was ahead in the ego's lane inside the ego's worst-case stopping
    distance (see the module docstring)."""
    spawn = recording.spawn
    if id(other) not in spawn or spawn[id(other)][0] != spawn[id(ego)][0]:
        return False
    gap = recording.gap_at_reset(ego, other)
    centre_ahead = gap > -(ego.LENGTH + other.LENGTH) / 2
    return centre_ahead and (gap <= 0 or worst_case_need(
        spawn[id(ego)][2], spawn[id(other)][2], gap, IDMVehicle.ACC_MAX) > EGO_BRAKE_MPS2)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("bench", type=Path, help="a bench folder or its episodes.csv")
    parser.add_argument("--controllers", help="only these (comma-separated)")
    args = parser.parse_args()
    try:
        crashed = select_rows(args.bench, lambda r: float(r["crashed"]), args.controllers)
    except UsageError as exc:
        print(f"collision_causes: {exc}", file=sys.stderr)
        return 2
    counts: Counter = Counter()
    for r in crashed:
        ego = int(float(r.get("ego") or 0))
        story = crash_story(spec_from_row(r), ego)
        if story is None:  # the rerun did not crash: the row is not reproduced
            print(f"{r['controller']} seed {r['seed']} ego {ego}: the rerun did not crash",
                  file=sys.stderr)
            return 1
        fault = "at fault" if float(r["crashed_at_fault"]) else "not at fault"
        spawn = ", spawned unsafe" if story["spawned_unsafe"] else ""
        spawn += ", other crashed first" if story["other_crashed_first"] else ""
        spawn += {True: ", unavoidable by braking", None: ", braking undecided",
                  False: ""}[story["unavoidable"]]
        counts[(r["controller"], story["cause"], fault + spawn)] += 1
        who = f" ego {ego}" if multi_ego.is_multi_ego(r["env"]) else ""
        print(f"{r['controller']} {r['env']} d={float(r['density']):g} seed {r['seed']}{who} "
              f"{r['params']}: t={story['t_s']:.1f} s, {story['cause']}, {fault}{spawn}, ego "
              f"{story['ego_speed_mps']:.1f} m/s, other {story['other_speed_mps']:.1f} m/s")
    print(f"{len(crashed)} collisions")
    for (controller, cause, fault), n in sorted(counts.items()):
        print(f"  {controller}: {cause}, {fault}: {n}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
