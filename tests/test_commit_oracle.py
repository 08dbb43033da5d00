"""The reacting-traffic bound (`apf_highway.tools.commit_oracle`) on scenes made by hand: an
empty junction is crossed by committing at once, a car that would hit a blind ego makes the
first commit fail and a later one succeed, a standing car on the path leaves no arrival."""

from types import SimpleNamespace

import numpy as np
import pytest

from apf_highway.controller import APFController
from apf_highway.highway import staged_route_scene
from apf_highway.tools.commit_oracle import blind, bound, disc_gap

START_EGO = (("o0", "ir0", 0), 62.0, 10.0)  # about intersection-v0's own start, turning left


def _bound(cars, seconds=15.0, every=1.0, gap=1.0):
    env, obs = staged_route_scene("intersection-v0", START_EGO, cars,
                                  {"destination": "o1", "duration": seconds})
    try:
        driver = APFController("focal-relative")
        driver.reset(env)
        return bound(env, driver, obs, seconds, gap, every)
    finally:
        env.close()


def test_an_empty_junction_is_crossed_by_the_first_commit():
    arrival, commit_s, commits = _bound([])
    assert commit_s == 0.0 and arrival is not None and arrival < 10.0 and commits >= 1


def test_a_car_that_hits_a_blind_ego_makes_the_oracle_commit_later():
    """The car from the left of `tests/test_crossing.py` (8 m/s, straight on): an ego going on
    blind at once meets it, so the first commit fails; one after the car has gone arrives."""
    car = [(("o1", "ir1", 0), 64.0, 8.0, "o3")]
    arrival, commit_s, _ = _bound(car)
    assert arrival is not None and commit_s is not None and commit_s > 0.0
    free_arrival, _, _ = _bound([])
    assert arrival > free_arrival


def test_a_car_standing_on_the_turn_leaves_no_arrival():
    """A car standing (IDM, target speed 0) on the exit road, 5 m in: the trunk holds behind it
    and every commit runs into it (intersection-v0 clears a wreck, so the car is not one)."""
    standing = [(("il1", "o1", 0), 5.0, 0.0, "o1")]
    assert _bound(standing, seconds=10.0, every=2.0)[:2] == (None, None)


def test_the_disc_gap_of_two_boxes_in_line_10_m_apart():
    def car(x):
        return SimpleNamespace(position=np.array([x, 0.0]), heading=0.0)

    ego = car(0.0)
    core = SimpleNamespace(vehicle=ego, road=SimpleNamespace(vehicles=[ego, car(10.0)]))
    # nearest discs 10 - 2 x 5/3 m apart, less both radii of 1.3 m
    assert disc_gap(core) == pytest.approx(10.0 - 10.0 / 3.0 - 2.6)
    core.road.vehicles = [ego]
    assert disc_gap(core) == float("inf")


def test_a_blind_observation_keeps_only_the_ego():
    obs = np.ones((5, 7))
    seen = blind(obs)
    assert seen[0, 0] == 1.0 and not seen[1:, 0].any() and obs[1:, 0].all()


def test_a_rerun_with_its_csv_resumes_after_the_seeds_there(tmp_path, capsys):
    from apf_highway.tools.commit_oracle import main

    done = tmp_path / "bound.csv"
    done.write_text("seed,earliest_arrival_s,commit_s,commits\n1000,9.267,0.000,19\n1001,,,51\n")
    assert main(["--seeds", "1000:1002", "--csv", str(done)]) == 0  # nothing left to drive
    out = capsys.readouterr().out
    assert "arrivable by 13 s in 1 of 2 seeds" in out and "by 25 s in 1 of 2 seeds" in out
    assert main(["--gap", "-1"]) == 2
