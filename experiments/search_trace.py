"""Where the goal search's way slips: one line per policy step (or every --every seconds) of an
episode, with what the search finds from the scene the controller saw at that step.

Each line: the time [s], the ego's lane (highway-env's nearest), x [m] and speed [m/s], the
bumper gap to the car ahead in its lane [m] and that car's speed [m/s] ("-" for none), the lane
the controller steered for, then the search's way (`step.goal_search_from`, as if a change
towards the goal lane could start now): its first move (a change or not, and the speed it
lines up at, "cap" for the lane's own), and when it reaches the goal lane [s] ("none" where it
finds no way). A way that holds keeps its arrival time from line to line; one that slips moves
it later. The search is traced with or without `controller.goal_search_horizon_s` set (20 s
unless given); the controller drives with its own settings.

    python experiments/search_trace.py [--env exit-v0] [--controller focal-relative] [--seed 0]
                                       [--every 0.6] [--set KEY=VALUE ...] [--env-set KEY=VALUE ...]
"""

import argparse
import math
import sys

from apf_highway import step
from apf_highway.cli import episode_arguments, episode_spec
from apf_highway.controller import lane_scene
from apf_highway.episode import CONTROLLERS, EpisodeSpec, run_episode
from apf_highway.errors import UsageError
from apf_highway.fields import SHAPES

TRACE_HORIZON_S = 20.0
"""The search's horizon where the controller's own is 0 (off) [s]."""


def trace(spec: EpisodeSpec, every_s: float) -> tuple[list[tuple], object]:
    """(t [s], lane, x [m], speed [m/s], gap ahead [m], its speed [m/s], target lane, search
    result or None) every `every_s`, and the episode's metrics."""
    params = spec.params
    if params.controller.goal_search_horizon_s <= 0:
        params = params.with_overrides({"controller.goal_search_horizon_s": TRACE_HORIZON_S})
    fp, cp = params.field.values, params.controller.values
    rows: list[tuple] = []

    def on_frame(env, driver) -> None:
        core, decision = env.unwrapped, driver.last
        if decision is None or (rows and core.time < rows[-1][0] + every_s - 1e-6):
            return
        scene = lane_scene(decision.scene, cp["tau_pursuit_s"])
        found = step.goal_search_from(scene, True, fp, cp)
        nb = step.neighbours(scene.ego_sd[0], scene.lane_d, scene.obs_sd, scene.obs_v,
                             scene.lane_width_m, fp, cp["oncoming_speed_mps"])
        ego = core.vehicle
        rows.append((float(core.time), int(ego.lane_index[2]), float(ego.position[0]),
                     float(ego.speed), float(nb.gap_front[scene.current]),
                     float(nb.v_front[scene.current]), int(decision.target_lane),
                     found if found[0] else None))

    metrics = run_episode(spec, on_frame=on_frame)
    return rows, metrics


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    episode_arguments(parser, "exit-v0", 0, ", ".join(CONTROLLERS))
    parser.add_argument("--every", type=float, default=0.6, help="seconds between lines")
    args = parser.parse_args()
    try:
        if not 0.0 <= args.every <= 60.0:
            raise UsageError(f"--every {args.every!r} must be in [0, 60] s")
        spec = episode_spec(args.env, args.controller, args.seed, args.set, args.env_set)
        if spec.controller not in SHAPES:
            raise UsageError(f"{args.controller} has no goal search; trace an APF controller")
        rows, metrics = trace(spec, args.every)
    except UsageError as exc:
        print(f"search_trace: {exc}", file=sys.stderr)
        return 2
    for t, lane, x, speed, gap, v_ahead, target, found in rows:
        if found is None:
            way = "no way"
        else:
            _, change, v_next, frame = found
            speed_text = "cap" if v_next == float("inf") else f"{v_next:4.1f}"
            way = (f"{'change' if change else 'stay  '} at {speed_text}, goal lane at "
                   f"{t + frame * step.SEARCH_DT_S:5.1f} s")
        ahead = f"{gap:5.1f} m at {v_ahead:4.1f}" if math.isfinite(gap) else "    -          "
        print(f"t {t:5.1f} s  lane {lane}  x {x:6.1f} m  {speed:5.1f} m/s  ahead {ahead}  "
              f"target {target}  search: {way}")
    print(f"arrived {metrics.arrived}, crashed {metrics.crashed}, off road {metrics.offroad}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
