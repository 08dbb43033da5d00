"""apf_highway/tools/compare_episodes.py pairs a bench folder with its own episodes.csv."""

import sys

import pytest
from experiment_scripts import load

from apf_highway.cli import main as cli

pytestmark = pytest.mark.episode


def _compare(monkeypatch, capsys, old, new) -> tuple[int, str]:
    monkeypatch.setattr(sys, "argv", ["compare_episodes.py", str(old), str(new)])
    code = load("compare_episodes").main()
    return code, capsys.readouterr().out


def test_a_bench_folder_matches_its_own_csv_and_itself(tmp_path, monkeypatch, capsys):
    out = tmp_path / "bench"
    assert cli(["bench", "--env", "highway-fast-v0", "--controllers", "focal-relative,idm-mobil",
                "--seeds", "2000:2002", "--env-set", "duration=3", "--workers", "1",
                "--out", str(out)]) == 0
    capsys.readouterr()
    code, text = _compare(monkeypatch, capsys, out, out / "episodes.csv")  # store vs CSV
    assert code == 0 and text.startswith("4 episodes in both runs, 4 identical")
    code, text = _compare(monkeypatch, capsys, out, out)  # full precision
    assert code == 0 and text.startswith("4 episodes in both runs, 4 identical")
    rows = (out / "episodes.csv").read_text().splitlines()
    header, first = rows[0].split(","), rows[1].split(",")
    first[header.index("distance_m")] = "1"  # one episode drove elsewhere
    (tmp_path / "edited.csv").write_text("\n".join([rows[0], ",".join(first), *rows[2:]]) + "\n")
    code, text = _compare(monkeypatch, capsys, out, tmp_path / "edited.csv")
    assert code == 1 and "4 episodes in both runs, 3 identical" in text


def test_a_folder_without_a_store_is_refused_and_left_empty(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(sys, "argv", ["compare_episodes.py", str(tmp_path), str(tmp_path)])
    assert load("compare_episodes").main() == 2
    assert "holds no results.sqlite" in capsys.readouterr().err
    assert not any(tmp_path.iterdir())


def test_an_ignored_parameter_is_taken_off_the_params_and_nothing_else():
    without = load("compare_episodes").without
    params = '{"steering.heading_offset_max_rad":0.785,"env.duration":25,"sim.stock":true}'
    assert without(params, ["steering.heading_offset_max_rad", "sim.stock"]) == (
        '{"env.duration":25}')
    assert without(params, ["field.kv"]) == params
