"""experiments/spawn_gaps.py and experiments/slow_lane_change.py: bad input exits 2 with one
line; spawn_gaps judges a seed as the hindsight replay does."""

import sys

import pytest
from experiment_scripts import load


@pytest.mark.parametrize(("script", "argv", "message"), [
    ("spawn_gaps", ["--seeds", "5:x"], "is not A:B"),
    ("spawn_gaps", ["--density", "0"], "must be > 0"),
    ("slow_lane_change", ["--caps", "0.5,abc"], "not a comma list"),
    ("slow_lane_change", ["--caps", "2.0"], "(0, pi/2]"),
])
def test_bad_input_is_refused_with_one_line(script, argv, message, monkeypatch, capsys):
    monkeypatch.setattr(sys, "argv", [f"{script}.py", *argv])
    assert load(script).main() == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1


def test_a_spawn_too_close_for_the_road_limit_is_too_close_for_comfort():
    """Braking at 6 m/s^2 at once stops sooner than any braking within nuPlan's bounds, so a
    spawn inside its worst-case gap is inside the comfortable one too; density 3 (seeds
    2000-2011) has both kinds, and spawns that are only too close for comfort."""
    verdicts = [load("spawn_gaps").too_close(3.0, seed) for seed in range(2000, 2012)]
    assert all(v["within nuPlan's bounds"] for v in verdicts if v["at 6 m/s^2"])
    assert any(v["at 6 m/s^2"] for v in verdicts)
    assert any(v["within nuPlan's bounds"] and not v["at 6 m/s^2"] for v in verdicts)
    assert not all(v["within nuPlan's bounds"] for v in verdicts)
