"""apf_highway/tools/exit_oracle.py: the search finds the exit on an empty road about as soon as
driving there at full speed allows, none through a lane that is a wall of cars, later with a
gap or the speed limits asked, and never within too short an episode; bad input exits 2 with
one line; the recorded traffic leaves the ego's lane empty."""

import sys

import numpy as np
import pytest
from experiment_scripts import load

oracle = load("exit_oracle")
LIMITS = tuple(26 - 3.4 * k for k in range(7))


def traffic(cars_at, duration_s=18.0, dt=0.2, x0=140.0, v0=25.0):
    """Synthetic traffic: cars_at(t) -> [(lane, x, speed)] at each frame."""
    frames = [cars_at(i * dt) for i in range(int(round(duration_s / dt)) + 1)]
    return oracle.Traffic(dt, duration_s, x0, v0, frames, LIMITS)


def test_an_empty_road_is_left_as_soon_as_full_speed_gets_there():
    """From x = 140 m at 25 m/s, at most 30 m/s (6 m/s^2 up): x = 400 m at about 8.8 s; the
    six changes of 1 s fit on the way, the last counted from its middle."""
    t = oracle.earliest_exit(traffic(lambda t: []))
    assert t is not None and 8.4 <= t <= 9.4


def test_a_lane_full_of_cars_cannot_be_crossed():
    """Lane 3 holds a car every 6 m from x = -200 to 1000 m (bumpers 1 m apart) at 15 m/s."""
    wall = np.arange(-200.0, 1000.0, 6.0)
    assert oracle.earliest_exit(traffic(lambda t: [(3, x + 15.0 * t, 15.0) for x in wall])) is None


def test_gaps_limits_and_short_episodes_only_delay_or_prevent_the_exit():
    rng = np.random.default_rng(7)
    cars = [(int(k), float(x)) for k, x in zip(rng.integers(1, 6, 20),
                                                rng.uniform(150.0, 330.0, 20), strict=True)]

    def cars_at(t):
        return [(k, x + LIMITS[k] * t, LIMITS[k]) for k, x in cars]

    base = oracle.earliest_exit(traffic(cars_at))
    assert base is not None
    gapped = oracle.earliest_exit(traffic(cars_at), gap_m=5.0)
    lawful = oracle.earliest_exit(traffic(cars_at), speed_limits=True)
    slower = oracle.earliest_exit(traffic(cars_at), change_time_s=2.0)
    timed = oracle.earliest_exit(traffic(cars_at), gap_m=5.0, rear_time_gap_s=0.5)
    assert timed is None or gapped is not None and timed >= gapped
    for later in (gapped, lawful, slower, timed):
        assert later is None or later >= base
    assert lawful is None or lawful > base  # lane 0's limit (26) is under the ego's 30
    assert oracle.earliest_exit(traffic(cars_at, duration_s=base - 0.4)) is None


def test_the_gap_behind_a_car_grows_with_its_speed():
    """A car at x = 100 m, 5 m long: 2 m of bumper gap ahead of it for the ego's centre up to
    93 m, and behind it 2 m + 0.5 s x 10 m/s from 112 m on; other lanes are free."""
    x = np.array([92.0, 93.5, 100.0, 111.5, 112.0])
    free = oracle.free_cells([(2, 100.0, 10.0)], 3, x, 5.0, gap_m=2.0, rear_time_gap_s=0.5)
    assert free[2].tolist() == [True, False, False, False, True]
    assert free[[0, 1]].all()


@pytest.mark.parametrize(("argv", "message"), [
    (["--seeds", "5:x"], "is not A:B"),
    (["--change-time", "0"], "must be in (0, 10] s"),
    (["--gap", "-1"], "must be in [0, 100] m"),
    (["--rear-time-gap", "11"], "must be in [0, 10] s"),
])
def test_bad_input_is_refused_with_one_line(argv, message, monkeypatch, capsys):
    monkeypatch.setattr(sys, "argv", ["exit_oracle.py", *argv])
    assert oracle.main() == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1


@pytest.mark.episode
def test_the_recorded_traffic_keeps_out_of_the_egos_lane():
    recorded = oracle.record_traffic(2000)
    assert recorded.limits_mps == pytest.approx(LIMITS)
    assert len(recorded.frames) == int(round(recorded.duration_s / recorded.dt_s)) + 1
    assert recorded.frames[0]
    assert all(lane != 0 for frame in recorded.frames for lane, _, _ in frame)
    assert recorded.v0_mps == pytest.approx(25.0)
