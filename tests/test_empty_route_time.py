"""experiments/studies/empty_route_time.py: the least time a route takes, on an empty road."""

import sys

import pytest
from experiment_scripts import load


@pytest.mark.episode
def test_the_empty_roundabout_leaves_under_a_second_of_the_envs_11_s():
    """From highway-env's own start the ego reaches the exit road, with no car to yield to,
    after 10-11 s: any yield longer than the rest of roundabout-v0's 11 s leaves no arrival."""
    t = load("empty_route_time").time_to_exit("roundabout-v0", "focal-relative")
    assert t is not None and 10.0 < t < 11.0


def test_an_env_that_is_not_staged_is_refused_with_one_line(monkeypatch, capsys):
    monkeypatch.setattr(sys, "argv", ["empty_route_time.py", "--env", "highway-v0"])
    assert load("empty_route_time").main() == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "not staged here" in err
