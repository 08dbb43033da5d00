"""Any driver: the interface, a driver of one's own by import path, bad names refused."""

import json
import sqlite3

import pytest

from apf_highway.cli import main
from apf_highway.controller import APFController
from apf_highway.driver import Driver, import_driver
from apf_highway.errors import UsageError
from apf_highway.highway import IDMReference


def test_the_built_in_drivers_are_drivers():
    for driver in (APFController("focal-relative"), IDMReference(30.0)):
        assert isinstance(driver, Driver)
        assert driver.env_config("highway-v0")["action"]["type"] == "ContinuousAction"
    assert APFController("circular").name == "circular"


@pytest.mark.parametrize("name, message", [
    ("no_such_module:Driver", "cannot import 'no_such_module'"),
    ("drivers_for_tests:Missing", "drivers_for_tests has no 'Missing'"),
    ("drivers_for_tests:NoAct", "made a NoAct, not a driver: it lacks act"),
    ("json:dumps", "calling dumps() failed (TypeError"),
    (":KeepLane", "is not pkg.module:attr"),
    ("drivers_that_raise:Driver", "importing 'drivers_that_raise' raised RuntimeError: this"),
])
def test_a_name_that_makes_no_driver_is_one_line(name, message, capsys, tmp_path):
    with pytest.raises(UsageError, match=message.replace("(", r"\(").replace(")", r"\)")):
        import_driver(name)
    assert main(["bench", "--controllers", name, "--seeds", "0:1", "--out",
                 str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and message in err
    assert not (tmp_path / "o").exists()


@pytest.mark.episode
def test_a_driver_of_ones_own_runs_an_episode_with_its_own_observation_and_action(capsys):
    assert main(["episode", "--env", "highway-fast-v0", "--controller",
                 "drivers_for_tests:KeepLane", "--seed", "2000", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["controller"] == "drivers_for_tests:KeepLane" and data["sim_time_s"] > 0


@pytest.mark.episode
def test_a_driver_of_ones_own_is_benched_and_paired_like_a_built_in(tmp_path, capsys):
    out = tmp_path / "bench"
    assert main(["bench", "--env", "highway-fast-v0", "--controllers",
                 "focal-relative,drivers_for_tests:make_keep_lane", "--seeds", "2000:2003",
                 "--env-set", "duration=5", "--workers", "2", "--baseline", "focal-relative",
                 "--quiet", "--out", str(out)]) == 0
    stored = sqlite3.connect(out / "results.sqlite").execute(
        "SELECT DISTINCT controller FROM episodes").fetchall()
    assert sorted(stored) == [("drivers_for_tests:make_keep_lane",), ("focal-relative",)]
    compared = (out / "compare.csv").read_text()
    assert "drivers_for_tests:make_keep_lane,focal-relative,highway-fast-v0" in compared
    assert main(["compare", str(out), "--baseline", "drivers_for_tests:make_keep_lane"]) == 0


@pytest.mark.episode
@pytest.mark.parametrize("name, message", [
    ("drivers_for_tests:WrongAction", "wrong-action's act returned (1, 2), not an action of"),
    ("drivers_for_tests:make_nan_action", "act returned array([nan,  0.], dtype=float32)"),
])
def test_an_action_outside_the_action_space_is_one_line_and_stores_nothing(name, message, capsys,
                                                                           tmp_path):
    out = tmp_path / "bench"
    assert main(["bench", "--env", "highway-fast-v0", "--controllers", name, "--seeds", "2000:2001",
                 "--env-set", "duration=2", "--workers", "1", "--quiet", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and message in err, err
    rows = sqlite3.connect(out / "results.sqlite").execute("SELECT count(*) FROM episodes")
    assert rows.fetchone()[0] == 0
