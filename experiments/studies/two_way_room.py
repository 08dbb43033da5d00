"""Is there time to overtake on two-way-v0 within the lane's speed limit? Per seed, an episode
is driven (focal-relative by default) with every car recorded (`hindsight.Recording`); from the
frame at which the last oncoming car has passed the ego (before it, the oncoming lane is taken),
against the car then nearest ahead of the ego in its lane, as that car drove to the episode's
end:

- the gain an overtake needs on it [m]: the bumper gap to it, both car lengths, and the rear gap
  a return asks (`safe_gap_min_m` + `safe_gap_rear_s` x that car's mean speed), as the
  controller's overtake rule counts it (`step.overtake_clear`);
- the time that gain takes at the lane's speed limit against the car's mean speed over the rest
  of the episode, beside the time left;
- whether the overtake, at the limit for that time and `overtake_return_s` more, is over
  `overtake_end_margin_m` before the road's end, and passes at more than `lane_gain_mps` above
  the car (the controller's own conditions to enter one, `step.overtake_clear`).

Seeds whose episode overtook (the car ahead then is another) or crashed, or whose oncoming cars
never passed the ego, are skipped. Prints a line per seed, then how many have the time.

    python experiments/studies/two_way_room.py [--seeds 1000:1100] [--controller focal-relative]
"""

import argparse
import sys

from apf_highway import hindsight
from apf_highway.bench import parse_seeds
from apf_highway.cli import episode_spec
from apf_highway.episode import CONTROLLERS, run_episode
from apf_highway.errors import UsageError


def room(controller: str, seed: int) -> dict | None:
    """The seed's overtake room (module docstring) as a dict, or None when the episode overtook,
    crashed, or the oncoming cars never passed the ego."""
    spec = episode_spec("two-way-v0", controller, seed)
    recording, seen = hindsight.Recording(), {}

    def on_frame(env, driver) -> None:
        recording(env)
        seen["core"] = env.unwrapped

    metrics = run_episode(spec, on_frame=on_frame)
    if metrics.overtook or metrics.crashed:
        return None
    core = seen["core"]
    ego, cars = core.vehicle, [v for v in core.road.vehicles if v is not core.vehicle]
    oncoming = [v for v in cars if recording.spawn[id(v)][0][:2] != recording.spawn[id(ego)][0][:2]]
    same_way = [v for v in cars if v not in oncoming]
    for t_clear, where in recording.track:  # noqa: B007 (the frame it stops at)
        ego_x = where[id(ego)][0]
        if all(where[id(v)][0] < ego_x for v in oncoming):
            break
    else:
        return None
    ahead = [v for v in same_way if where[id(v)][0] > ego_x]
    if not ahead:
        return None
    car = min(ahead, key=lambda v: where[id(v)][0])
    t_end, last = recording.track[-1]
    left_s = t_end - t_clear
    if left_s <= 0:
        return None
    v_car = (last[id(car)][0] - where[id(car)][0]) / left_s
    cp = spec.params.controller
    gap = where[id(car)][0] - ego_x - (ego.LENGTH + car.LENGTH) / 2
    gain = gap + ego.LENGTH + car.LENGTH + cp.safe_gap_min_m + cp.safe_gap_rear_s * v_car
    limit = core.road.network.get_lane(recording.spawn[id(ego)][0]).speed_limit
    needed = gain / (limit - v_car) if limit > v_car else float("inf")
    lane = core.road.network.get_lane(recording.spawn[id(ego)][0])
    room_m = lane.length - cp.overtake_end_margin_m - ego_x
    return {"clear_s": t_clear, "gap_m": gap, "car_mps": v_car, "gain_m": gain,
            "needed_s": needed, "left_s": left_s, "limit_mps": limit,
            "room_m": room_m, "before_end": limit * (needed + cp.overtake_return_s) <= room_m,
            "fast_enough": limit - v_car > cp.lane_gain_mps}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", default="1000:1100", help="A:B or a,b,c")
    parser.add_argument("--controller", default="focal-relative", help=", ".join(CONTROLLERS))
    args = parser.parse_args()
    try:
        seeds = parse_seeds(args.seeds)
        episode_spec("two-way-v0", args.controller, seeds[0])  # the names, checked
    except UsageError as exc:
        print(f"two_way_room: {exc}", file=sys.stderr)
        return 2
    judged = fits = before_end = entered = 0
    for seed in seeds:
        r = room(args.controller, seed)
        if r is None:
            print(f"seed {seed}: skipped (overtook, crashed, or never clear)")
            continue
        judged += 1
        fits += r["needed_s"] <= r["left_s"]
        before_end += r["needed_s"] <= r["left_s"] and r["before_end"]
        entered += r["needed_s"] <= r["left_s"] and r["before_end"] and r["fast_enough"]
        print(f"seed {seed}: clear at {r['clear_s']:.1f} s, car ahead {r['gap_m']:.0f} m at "
              f"{r['car_mps']:.2f} m/s (limit {r['limit_mps']:.0f}), gain {r['gain_m']:.0f} m in "
              f"{r['needed_s']:.0f} s, {r['left_s']:.0f} s left"
              f"{'' if r['before_end'] else ', not over before the end margin'}"
              f"{'' if r['fast_enough'] else ', gain under lane_gain_mps'}", flush=True)
    print(f"{fits} of {judged} judged seeds leave the time to overtake within the limit; "
          f"{before_end} also over before the road's end margin; {entered} also passing "
          "faster than lane_gain_mps (what the controller enters)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
