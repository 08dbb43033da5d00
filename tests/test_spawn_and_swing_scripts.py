"""experiments/studies/spawn_gaps.py, slow_lane_change.py, overspeed.py, lane_trace.py and
two_way_room.py: bad input exits 2 with one line; spawn_gaps judges a seed as the hindsight
replay does; overspeed's table; lane_trace's entries; two_way_room's room on a test seed."""

import sys

import pytest
from experiment_scripts import load


@pytest.mark.parametrize(("script", "argv", "message"), [
    ("spawn_gaps", ["--seeds", "5:x"], "is not A:B"),
    ("spawn_gaps", ["--density", "0"], "must be > 0"),
    ("slow_lane_change", ["--caps", "0.5,abc"], "not a comma list"),
    ("slow_lane_change", ["--caps", "2.0"], "(0, pi/2]"),
    ("overspeed", ["/no/such/run"], "cannot read episodes"),
    ("lane_trace", ["--controller", "nope"], "unknown controller"),
    ("lane_trace", ["--set", "controller.nope=1"], "unknown parameter"),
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


def _episodes_csv(path, rows, columns):
    lines = [",".join(columns)] + [",".join(str(r[c]) for c in columns) for r in rows]
    path.write_text("\n".join(lines) + "\n")


def test_overspeed_counts_the_compliant_episodes_and_the_largest_excess(tmp_path):
    columns = ("controller", "env", "density", "params", "seed", "max_overspeed_mps",
               "speed_limit_ok")
    rows = [dict(controller="a", env="exit-v0", density=1.5, params="{}", seed=s,
                 max_overspeed_mps=over, speed_limit_ok=int(over <= 2.23))
            for s, over in enumerate((0.0, 1.0, 6.0))]
    _episodes_csv(tmp_path / "episodes.csv", rows, columns)
    from apf_highway.compare import load_rows
    table = load("overspeed").overspeed_table(load_rows(tmp_path / "episodes.csv"))
    assert table == [("exit-v0", "a", 1.5, "{}", 3, pytest.approx(2 / 3), 1.0, 6.0)]


def test_overspeed_refuses_a_run_without_the_metric(tmp_path, monkeypatch, capsys):
    columns = ("controller", "env", "density", "params", "seed")
    _episodes_csv(tmp_path / "episodes.csv", [dict(controller="a", env="exit-v0", density=1,
                                                   params="{}", seed=0)], columns)
    monkeypatch.setattr(sys, "argv", ["overspeed.py", str(tmp_path / "episodes.csv")])
    assert load("overspeed").main() == 2
    err = capsys.readouterr().err
    assert "no max_overspeed_mps" in err and err.count("\n") == 1


def test_lane_trace_lists_each_lane_the_ego_enters():
    """exit-v0 on a test seed: the first entry is the start lane at the reset, and every entry
    is a lane other than the one before, in time order."""
    from apf_highway.episode import EpisodeSpec

    entries, metrics = load("lane_trace").lane_entries(EpisodeSpec("exit-v0", "focal-relative",
                                                                   2041))
    assert entries[0][0] == 0.0 and entries[0][1] == ("0", "1", 0)
    assert all(a[1] != b[1] and a[0] < b[0] for a, b in zip(entries, entries[1:], strict=False))
    assert len(entries) >= 2 and metrics.steps > 10


@pytest.mark.episode
def test_two_way_room_is_refused_bad_input_and_judges_a_seed(monkeypatch, capsys):
    """two_way_room: an unknown controller exits 2 with one line; on a test seed the gain an
    overtake needs covers the gap to the car ahead and both car lengths, and the time it needs
    at the limit is that gain over the speed difference; the end margin and the speed gain are
    the controller's own conditions."""
    script = load("two_way_room")
    monkeypatch.setattr(sys, "argv", ["two_way_room.py", "--controller", "nope"])
    assert script.main() == 2
    err = capsys.readouterr().err
    assert "unknown controller" in err and err.count("\n") == 1
    r = script.room("idm-mobil", 2000)
    assert r is not None and r["gain_m"] >= r["gap_m"] + 10.0
    assert 0.0 < r["car_mps"] < r["limit_mps"]
    assert r["needed_s"] == pytest.approx(r["gain_m"] / (r["limit_mps"] - r["car_mps"]))
    assert 0.0 < r["clear_s"] < 40.0 and r["left_s"] == pytest.approx(40.0 - r["clear_s"], abs=0.2)
    # the road's end: 800 m less the 150 m margin, less where the ego is when the lane clears
    assert 0.0 < r["room_m"] < 650.0
    assert r["before_end"] == (r["limit_mps"] * (r["needed_s"] + 2.5) <= r["room_m"])
    assert r["fast_enough"] == (r["limit_mps"] - r["car_mps"] > 2.0)
