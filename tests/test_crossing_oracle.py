"""The crossing ceiling's search (`apf_highway.tools.crossing_oracle`) on traffic made by hand:
an empty road gives the physics' own earliest arrival, a car standing on the path forbids it, and
a car that clears the path in time delays it by what waiting costs."""

import numpy as np
import pytest

from apf_highway.route import path_table
from apf_highway.tools.crossing_oracle import FRAME_S, Traffic, earliest_arrival

SIM_DT = 1.0 / 15.0


def _traffic(cars_at, seconds=20.0, limit=10.0):
    """A straight 200 m path along x at `limit` [m/s], the ego at rest at s = 0 aiming for
    s = 50 m; cars_at(t) -> the (x, y, heading) rows of the other cars at time t [s]."""
    s = np.arange(0.0, 200.0, 1.0)
    path = path_table(s, 0.0, 0.0, s, 4.0, limit, 0.0, 0.0)
    frames = [np.array(cars_at(k * SIM_DT), dtype=float).reshape(-1, 3)
              for k in range(int(round(seconds / SIM_DT)) + 1)]
    return Traffic(SIM_DT, 0.0, 0.0, 50.0, path, frames)


def test_an_empty_road_gives_the_time_of_accelerating_to_the_limit_and_cruising():
    # 3 m/s^2 to 10 m/s: 3.33 s and 16.7 m; the other 33.3 m at 10 m/s: 3.33 s
    t = earliest_arrival(_traffic(lambda t: []), 20.0, a_max_mps2=3.0)
    assert t == pytest.approx(20.0 / 3.0, abs=2 * FRAME_S)


def test_a_car_standing_on_the_path_leaves_no_arrival():
    assert earliest_arrival(_traffic(lambda t: [(30.0, 0.0, np.pi / 2)]), 20.0) is None


def test_a_car_that_clears_the_path_at_8_s_delays_the_arrival_past_8_s():
    crossing = _traffic(lambda t: [(30.0, 0.0, np.pi / 2)] if t < 8.0 else [])
    t = earliest_arrival(crossing, 20.0)
    free = earliest_arrival(_traffic(lambda t: []), 20.0)
    # the ego waits short of the car, then drives the last 20-odd metres from a crawl
    assert t is not None and 8.0 < t < 8.0 + free
    assert earliest_arrival(crossing, 8.0) is None  # not within 8 s


def test_a_larger_gap_never_arrives_earlier():
    passing = _traffic(lambda t: [(30.0, 8.0 - 2.0 * t, -np.pi / 2)])  # crosses at 4 s
    times = [earliest_arrival(passing, 20.0, gap_m=g) for g in (0.0, 1.0, 3.0)]
    assert all(t is not None for t in times) and times == sorted(times)


def test_a_bench_is_set_beside_the_arrivable_seeds_of_each_episode_length():
    from apf_highway.tools.crossing_oracle import against

    times = {1: 9.0, 2: 20.0, 3: None}
    rows = [{"controller": "x", "seed": s, "params": p, "arrived": a}
            for s, p, a in ((1, "{}", "1"), (2, "{}", "0"), (3, "{}", "0"),
                            (1, '{"env.duration":25}', "1"), (2, '{"env.duration":25}', "0"),
                            (3, '{"env.duration":25}', "1"))]
    assert against(rows, times, 13.0) == [
        "x, 13 s: arrived in 1 of the 1 seeds arrivable (100 %), and in 0 the bound calls "
        "unarrivable",
        "x, 25 s: arrived in 1 of the 2 seeds arrivable (50 %), and in 1 the bound calls "
        "unarrivable"]


def test_the_u_turns_arrival_is_the_road_past_it():
    """u-turn-v0: the route keeps the ego's start lane (the inner one), and arrival is on the
    road past the U-turn, 128 m + pi x 20 m along it; the traffic is recorded without the ego."""
    from apf_highway.tools.crossing_oracle import record_traffic

    traffic = record_traffic("u-turn-v0", 2000, 1.0)
    assert traffic.goal_s_m - traffic.s0_m == pytest.approx(128.0 + np.pi * 20.0, abs=1.5)
    assert len(traffic.frames) == 16 and all(len(f) == 6 for f in traffic.frames)
