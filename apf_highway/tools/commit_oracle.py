"""How often could the ego arrive if it knew when to go? A bound per seed in which the traffic
reacts to the ego, as highway-env's cars do.

`crossing_oracle` searches every speed profile against traffic recorded without the ego, so no
car brakes for it or yields to it. This bound re-simulates highway-env itself: the ego drives as
a shape's controller drives it without its own gap acceptance (the trunk: the fields alone hold
it, `routes.commit` false) and, at one chosen moment, *commits*: from then on it
drives the same route as on an empty road (the controller with every other car taken out of its
observation: its speed loop, the lanes' limits and the curves' caps, no car asks it anything),
and every car of the env reacts to it as they do to any ego (IDM following, the map's
priorities). A commit succeeds when the ego then arrives (`metrics.MetricsRecorder`'s test,
the same as the episodes') within the duration with no collision, and its box keeps `--gap`
metres to every car's box all the way (three discs of 1.3 m along each 5 m x 2 m box, as
`crossing_oracle`'s; a disc gap of 0 is no contact). Commit moments: every `--every` seconds of
the trunk from the reset, each tried on a deep copy of the env, the driver and the recorder;
the trunk arriving by itself counts as a success at its arrival.

So a seed is arrivable when one commit, chosen with hindsight, gets the ego through in time
keeping the gap: what a gap acceptance added to the controller could reach at best, if it took
one gap and then went. It is not a bound on every driver (the trunk holds where the controller
holds, a commit goes at the controller's pace, never faster, and never waits again); where
`crossing_oracle` (no car reacts) and this one (cars react, one commit) differ is what reacting
traffic gives or takes.

Prints each seed's earliest arrival [s] (or "none") and its commit time, then the shares
arrivable by each duration, and with `--against EPISODES.csv` the controller's arrivals beside
them. `--csv FILE` keeps a row a seed; a rerun with the same file resumes after the seeds there.

    python -m apf_highway.tools.commit_oracle [--env intersection-v0] [--seeds 1000:1100]
        [--controller focal-relative] [--duration 25] [--gap 1.0] [--every 0.5]
        [--workers 2] [--csv FILE] [--against EPISODES.csv ...]
"""

from __future__ import annotations

import argparse
import copy
import csv
import os
import sys
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass

import numpy as np

from apf_highway import route
from apf_highway.bench import parse_seeds
from apf_highway.compare import load_rows
from apf_highway.driver import make_driver
from apf_highway.errors import UsageError
from apf_highway.fields import SHAPES
from apf_highway.highway import default_config, make_env
from apf_highway.metrics import MetricsRecorder
from apf_highway.params import Params
from apf_highway.tools.crossing_oracle import ARRIVAL_ENVS, DISC_RADIUS_M, against, discs


@dataclass(frozen=True)
class SeedBound:
    """One seed's result: the earliest arrival [s] over the commits, the commit time [s] that
    gave it (the trunk's own arrival: its arrival time), or None for both; commits tried."""

    seed: int
    arrival_s: float | None
    commit_s: float | None
    commits: int


def disc_gap(core) -> float:
    """The smallest gap [m] between the ego's discs and any other car's (inf on an empty
    road)."""
    ego = core.vehicle
    others = [v for v in core.road.vehicles if v is not ego]
    if not others:
        return float("inf")
    mine = discs(np.array([ego.position[0]]), np.array([ego.position[1]]),
                  np.array([ego.heading]))[0]  # (3, 2)
    xs = np.array([v.position for v in others])
    near = np.hypot(*(xs - ego.position).T) < 15.0
    if not near.any():
        return float("inf")
    theirs = discs(xs[near, 0], xs[near, 1], np.array([v.heading for v in others])[near])
    d = np.linalg.norm(mine[None, :, None, :] - theirs[:, None, :, :], axis=-1)
    return float(d.min() - 2 * DISC_RADIUS_M)


def blind(obs: np.ndarray) -> np.ndarray:
    """The observation with every row but the ego's marked absent (presence 0)."""
    seen = np.array(obs, copy=True)
    seen[1:, 0] = 0.0
    return seen


def _crashed(core) -> bool:
    return bool(core.vehicle.crashed)


def commit(env, driver, recorder, obs, end_s: float, gap_m: float) -> float | None:
    """Drive a committed ego (module docstring) on `env` from its state now: its arrival time
    [s], or None on a collision, a gap under `gap_m` [m] or no arrival by `end_s`."""
    core = env.unwrapped
    done = False
    while not done and core.time < end_s - 1e-9:
        obs, _, terminated, truncated, _ = env.step(driver.act(blind(obs)))
        recorder.update(core, 0.0, 0.0)
        done = terminated or truncated
        if _crashed(core) or disc_gap(core) < gap_m:
            return None
        if recorder.arrived:
            return float(core.time)
    return None


def bound(env, driver, obs, duration_s: float, gap_m: float, every_s: float
          ) -> tuple[float | None, float | None, int]:
    """The earliest arrival [s] over the commits on a reset `env` whose `driver` is reset, the
    commit time [s] that gave it (None, None when no commit arrives), and the commits tried."""
    core = env.unwrapped
    recorder = MetricsRecorder(1.0 / core.config["policy_frequency"], route.plan(core),
                               route.arrival_test(core), route.off_route_roads(core))
    best: tuple[float, float] | None = None  # (arrival, commit)
    commits, next_commit, done = 0, 0.0, False
    while not done and (best is None or core.time < best[0]):
        if core.time >= next_commit - 1e-9:
            next_commit += every_s
            commits += 1
            arrival = commit(*copy.deepcopy((env, driver, recorder, obs)), duration_s, gap_m)
            if arrival is not None and (best is None or arrival < best[0]):
                best = (arrival, float(core.time))
        obs, _, terminated, truncated, _ = env.step(driver.act(obs))
        recorder.update(core, 0.0, 0.0)
        done = terminated or truncated or _crashed(core)
        if recorder.arrived and not _crashed(core) and (best is None or core.time < best[0]):
            best = (float(core.time), float(core.time))  # the trunk's own arrival
    return (None, None, commits) if best is None else (best[0], best[1], commits)


def bound_seed(env_id: str, seed: int, controller: str, duration_s: float, gap_m: float,
               every_s: float) -> SeedBound:
    """`bound` on one seed of `env_id`, the ego driven by `controller` with its defaults but
    no gap acceptance of its own (`routes.commit` false: the bound's commit is the only one)."""
    driver = make_driver(controller, Params().with_overrides({"routes.commit": False}))
    env = make_env(env_id, env_config={"duration": duration_s},
                   driver_config=driver.env_config(env_id))
    try:
        obs, _ = env.reset(seed=seed)
        driver.reset(env)
        return SeedBound(seed, *bound(env, driver, obs, duration_s, gap_m, every_s))
    finally:
        env.close()


def _resumed(path: str | None) -> dict[int, SeedBound]:
    """The seeds already in `path` (a previous run's --csv), or none."""
    if not path or not os.path.exists(path):
        return {}
    out = {}
    with open(path, newline="") as fh:
        for r in csv.DictReader(fh):
            arrival, commit_s = (float(r[k]) if r[k] else None
                                 for k in ("earliest_arrival_s", "commit_s"))
            out[int(r["seed"])] = SeedBound(int(r["seed"]), arrival, commit_s,
                                            int(r["commits"]))
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", default="intersection-v0", choices=ARRIVAL_ENVS)
    parser.add_argument("--seeds", default="1000:1100")
    parser.add_argument("--controller", default="focal-relative", choices=SHAPES)
    parser.add_argument("--duration", type=float, default=25.0,
                        help="the episode's length [s]; the shares are given by it and by the "
                             "env's own")
    parser.add_argument("--gap", type=float, default=1.0, help="disc gap to every car [m]")
    parser.add_argument("--every", type=float, default=0.5, help="commit moments apart [s]")
    parser.add_argument("--workers", type=int, default=1)
    parser.add_argument("--csv", help="a row a seed; resumed from when it exists")
    parser.add_argument("--against", action="append", default=[], metavar="EPISODES",
                        help="a bench's episodes.csv or folder to set beside the bound")
    args = parser.parse_args(argv)
    try:
        seeds = parse_seeds(args.seeds)
        if args.gap < 0 or args.duration <= 0 or args.every <= 0 or args.workers < 1:
            raise UsageError("--gap must be >= 0, --duration and --every > 0, --workers >= 1")
        own = float(default_config(args.env)["duration"])
        rows = [r for path in args.against for r in load_rows(path) if r["env"] == args.env]
        done = _resumed(args.csv)
    except (UsageError, OSError, ValueError, KeyError) as exc:
        print(f"commit_oracle: error: {exc}", file=sys.stderr)
        return 2
    todo = [s for s in seeds if s not in done]
    new_file = not (args.csv and os.path.exists(args.csv))
    out = open(args.csv, "a", newline="") if args.csv else None  # noqa: SIM115
    try:
        if out and new_file:
            out.write("seed,earliest_arrival_s,commit_s,commits\n")
        with ProcessPoolExecutor(args.workers) as pool:
            futures = [pool.submit(bound_seed, args.env, s, args.controller, args.duration,
                                   args.gap, args.every) for s in todo]
            for future in futures:
                b = future.result()
                done[b.seed] = b
                shown = "none" if b.arrival_s is None else (
                    f"{b.arrival_s:.2f} (commit at {b.commit_s:.2f})")
                print(f"seed {b.seed}: {shown}", flush=True)
                if out:
                    fmt = (lambda v: "" if v is None else f"{v:.3f}")  # noqa: E731
                    out.write(f"{b.seed},{fmt(b.arrival_s)},{fmt(b.commit_s)},{b.commits}\n")
                    out.flush()
    finally:
        if out:
            out.close()
    times = {s: done[s].arrival_s for s in seeds}
    for duration in sorted({own, args.duration}):
        if duration > args.duration:
            continue
        k = sum(1 for t in times.values() if t is not None and t <= duration + 1e-9)
        print(f"{args.env}, {args.controller} committing, gap {args.gap:g} m: arrivable by "
              f"{duration:g} s in {k} of {len(times)} seeds")
    for line in against(rows, times, own):
        print(line)
    return 0


if __name__ == "__main__":
    sys.exit(main())
