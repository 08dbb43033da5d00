"""Could any driver take exit-v0's exit in its 18 s? An optimistic search per seed.

The traffic is recorded as it drives with the ego held straight in the left lane, which none of
highway-env's exit-v0 cars drive (they spawn in lanes 1-5 with a probability that grows with the
lane's number, keep their lane, and follow only the car ahead: nothing reacts to the ego). Then a
search over a grid of the ego's position and speed finds whether an ego with these generous
abilities reaches the exit lane (lane 6, x = 400-500 m) in time (`earliest_exit`):

- any acceleration from -6 to +6 m/s^2 (highway-env's own cars' limit), any speed up to
  `V_MAX_MPS`; with `--speed-limits`, within each lane's limit (a change within the new
  lane's, as the controller drives);
- a lane change takes `--change-time` seconds (default 1.0; rounded up to whole frames; the
  controller's take 1.2-1.6 s), straddles both lanes all that time, and counts as in the new
  lane from its middle (as highway-env's nearest lane does);
- the only safety asked is a bumper gap of `--gap` metres (default 0: bumper to bumper) to
  every car ahead and behind in each lane it occupies, at every frame, and behind it
  `--rear-time-gap` seconds at that car's speed more (the controller asks 4 m and 0.5 s of an
  urgent change towards the exit, `safe_gap_min_m` and `safe_gap_rear_s`);
- the cars do not make room for it (they do not react to it: the one way this search is not
  optimistic; in the episodes a car's IDM brakes for an ego that cuts in ahead of it).

A seed the search cannot exit is one that no driver within those abilities exits without making
a car brake for it. Prints each seed's earliest exit time [s] (or "none"), then the share.

    python -m apf_highway.tools.exit_oracle [--seeds 1000:1100] [--change-time 1.0] [--gap 0]
                                      [--rear-time-gap 0] [--speed-limits]
"""

import argparse
import math
import sys
from dataclasses import dataclass

import numpy as np

from apf_highway.bench import parse_seeds
from apf_highway.errors import UsageError
from apf_highway.highway import make_env

X_MIN_M, X_MAX_M, X_STEP_M = 100.0, 700.0, 0.5
"""The search's grid of the ego's position along the road [m]."""
V_STEP_MPS, V_MAX_MPS = 0.6, 30.0
"""Its grid of speeds [m/s]: one step of it is 3 m/s^2 over exit-v0's 0.2 s frame."""
ACCELS_MPS2 = (-6.0, -3.0, 0.0, 3.0, 6.0)
EXIT_LANE = 6
EXIT_FROM_M, EXIT_TO_M = 400.0, 500.0
"""Where exit-v0's exit lane lies along the road [m] (highway-env 1.12.1's `ExitEnv`)."""


@dataclass(frozen=True)
class Traffic:
    """One seed's exit-v0 traffic, as `record_traffic` saw it."""

    dt_s: float
    """Frame period [s]."""
    duration_s: float
    x0_m: float
    """The ego's position along the road at the reset [m]."""
    v0_mps: float
    frames: list
    """The cars' (lane number, x [m], speed [m/s]) at every frame from the reset."""
    limits_mps: tuple
    """Each lane's speed limit [m/s], by lane number (the exit lane's last)."""


def record_traffic(seed: int) -> Traffic:
    """exit-v0 on `seed`, driven with no acceleration or steering (the ego keeps the left lane,
    where no car drives)."""
    env = make_env("exit-v0")
    try:
        env.reset(seed=seed)
        core = env.unwrapped
        dt = 1.0 / core.config["policy_frequency"]
        duration = float(core.config["duration"])
        ego = core.vehicle
        x0, v0 = float(ego.position[0]), float(ego.speed)
        network = core.road.network
        limits = tuple(float(network.get_lane(("1", "2", k)).speed_limit)
                       for k in range(EXIT_LANE + 1))

        def frame() -> list[tuple[int, float, float]]:
            return [(v.lane_index[2], float(v.position[0]), float(v.speed))
                    for v in core.road.vehicles if v is not ego]

        frames = [frame()]
        for _ in range(int(round(duration / dt))):
            env.step(np.zeros(2))
            frames.append(frame())
        return Traffic(dt, duration, x0, v0, frames, limits)
    finally:
        env.close()


def free_cells(cars: list[tuple[int, float, float]], lanes: int, x: np.ndarray,
               car_length_m: float, gap_m: float = 0.0, rear_time_gap_s: float = 0.0) -> np.ndarray:
    """(lanes, len(x)) mask: where in each lane the ego's centre keeps a bumper gap of `gap_m`
    [m] to every car ahead of it, and `gap_m` + `rear_time_gap_s` x that car's speed to every
    car behind it (cars `car_length_m` long, as the ego)."""
    free = np.ones((lanes, x.size), dtype=bool)
    for lane, xc, vc in cars:
        if 0 <= lane < lanes:
            behind = car_length_m + gap_m + rear_time_gap_s * max(vc, 0.0)
            free[lane] &= (x <= xc - car_length_m - gap_m) | (x >= xc + behind)
    return free


def _moved(state: np.ndarray, speeds: np.ndarray, dt: float) -> np.ndarray:
    """Every (speed, x) cell reachable in one frame from those set in `state` (nv, nx)."""
    out = np.zeros_like(state)
    nv = speeds.size
    for accel in ACCELS_MPS2:
        dv = int(round(accel * dt / V_STEP_MPS))
        lo, hi = max(0, -dv), min(nv, nv - dv)
        for i in np.flatnonzero(state[lo:hi].any(axis=1)) + lo:
            j = i + dv
            shift = int(round(speeds[j] * dt / X_STEP_M))
            if shift:
                out[j, shift:] |= state[i, :-shift]
            else:
                out[j] |= state[i]
    return out


def earliest_exit(traffic: Traffic, change_time_s: float = 1.0, gap_m: float = 0.0,
                  speed_limits: bool = False, rear_time_gap_s: float = 0.0,
                  car_length_m: float = 5.0) -> float | None:
    """The earliest time [s] at which the ego is counted in the exit lane, or None when it is
    not within the episode (module docstring). In each lane it occupies the ego keeps the gaps
    of `free_cells` (`gap_m`, `rear_time_gap_s`); with `speed_limits`, it drives within
    each lane's limit (a change within the new lane's). Lane k's change towards k+1 is `n`
    frames in a layer of its own (`change_time_s` / dt rounded up, at least 2: 1.5 s is 8
    frames of 0.2 s), blocked by the cars of both lanes; the ego counts as in lane k+1 from the
    layer's middle frame. Changes to the left are never needed, and not searched."""
    dt, lanes = traffic.dt_s, EXIT_LANE + 1
    x = np.arange(X_MIN_M, X_MAX_M + X_STEP_M / 2, X_STEP_M)
    speeds = np.arange(0.0, V_MAX_MPS + V_STEP_MPS / 2, V_STEP_MPS)
    allowed = np.ones((lanes, speeds.size, 1), dtype=bool)
    if speed_limits:
        allowed[:, :, 0] = speeds[None, :] <= np.array(traffic.limits_mps)[:, None] + 1e-9
    n = max(math.ceil(change_time_s / dt - 1e-9), 2)
    in_lane = np.zeros((lanes, speeds.size, x.size), dtype=bool)
    changing = np.zeros((lanes - 1, n - 1, speeds.size, x.size), dtype=bool)
    in_lane[0, int(np.argmin(np.abs(speeds - traffic.v0_mps))),
            int(np.argmin(np.abs(x - traffic.x0_m)))] = True
    on_exit = (x >= EXIT_FROM_M) & (x <= EXIT_TO_M)
    middle = (n - 1) // 2  # the first layer frame at or past the change's middle
    for step in range(1, min(len(traffic.frames), int(round(traffic.duration_s / dt)) + 1)):
        free = free_cells(traffic.frames[step], lanes, x, car_length_m, gap_m, rear_time_gap_s)
        free[EXIT_LANE] &= on_exit
        new_lane = np.zeros_like(in_lane)
        new_changing = np.zeros_like(changing)
        for k in range(lanes):
            moved = _moved(in_lane[k], speeds, dt)
            new_lane[k] |= moved & free[k] & allowed[k]
            if k + 1 < lanes:
                new_changing[k, 0] |= moved & free[k] & free[k + 1] & allowed[k + 1]
        for k in range(lanes - 1):
            both = free[k] & free[k + 1] & allowed[k + 1]
            for j in range(n - 1):
                moved = _moved(changing[k, j], speeds, dt)
                if j + 1 < n - 1:
                    new_changing[k, j + 1] |= moved & both
                else:
                    new_lane[k + 1] |= moved & free[k + 1] & allowed[k + 1]
        in_lane, changing = new_lane, new_changing
        if in_lane[EXIT_LANE].any() or changing[EXIT_LANE - 1, middle:].any():
            return step * dt
    return None


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", default="1000:1100", help="A:B or a,b,c")
    parser.add_argument("--change-time", type=float, default=1.0,
                        help="seconds a lane change takes [s]")
    parser.add_argument("--gap", type=float, default=0.0,
                        help="bumper gap kept to every car ahead and behind [m]")
    parser.add_argument("--rear-time-gap", type=float, default=0.0,
                        help="and behind, this time gap at the car's speed as well [s]")
    parser.add_argument("--speed-limits", action="store_true",
                        help="drive within each lane's speed limit")
    args = parser.parse_args()
    try:
        seeds = parse_seeds(args.seeds)
        if not (0.0 < args.change_time <= 10.0):
            raise UsageError(f"--change-time {args.change_time!r} must be in (0, 10] s")
        if not (0.0 <= args.gap <= 100.0):
            raise UsageError(f"--gap {args.gap!r} must be in [0, 100] m")
        if not (0.0 <= args.rear_time_gap <= 10.0):
            raise UsageError(f"--rear-time-gap {args.rear_time_gap!r} must be in [0, 10] s")
    except UsageError as exc:
        print(f"exit_oracle: {exc}", file=sys.stderr)
        return 2
    times = []
    for seed in seeds:
        t = earliest_exit(record_traffic(seed), args.change_time, args.gap, args.speed_limits,
                          args.rear_time_gap)
        times.append(t)
        print(f"seed {seed}: {'none' if t is None else f'{t:.1f} s'}", flush=True)
    found = [t for t in times if t is not None]
    print(f"{len(found)} of {len(seeds)} seeds can take the exit "
          f"({100.0 * len(found) / len(seeds):.0f} %)"
          + (f", median earliest {np.median(found):.1f} s" if found else ""))
    return 0


if __name__ == "__main__":
    sys.exit(main())
