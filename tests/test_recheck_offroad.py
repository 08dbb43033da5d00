"""experiments/studies/recheck_offroad.py reruns the episodes flagged off the road and recounts the
summaries, or writes nothing."""

import sys

import pytest
from experiment_scripts import load

from apf_highway.cli import main as cli

pytestmark = pytest.mark.episode


def _recheck(monkeypatch, capsys, *folders) -> tuple[int, str, str]:
    monkeypatch.setattr(sys, "argv", ["recheck_offroad.py", *map(str, folders), "--workers",
                                      "1"])
    code = load("recheck_offroad").main()
    captured = capsys.readouterr()
    return code, captured.out, captured.err


def _edit_cell(path, row: int, column: str, value: str) -> None:
    lines = path.read_text().split("\n")
    header = lines[0].split(",")
    cells = lines[row].split(",")
    cells[header.index(column)] = value
    lines[row] = ",".join(cells)
    path.write_text("\n".join(lines))


@pytest.fixture(scope="module")
def bench(tmp_path_factory):
    out = tmp_path_factory.mktemp("recheck") / "bench"
    assert cli(["bench", "--env", "highway-fast-v0", "--controllers", "focal-relative",
                "--seeds", "2000:2002", "--env-set", "duration=3", "--workers", "1",
                "--quiet", "--out", str(out)]) == 0
    return out


def test_a_flag_the_rerun_clears_gives_back_the_tables_as_written(bench, tmp_path, monkeypatch,
                                                                  capsys):
    folder = tmp_path / "tables"
    folder.mkdir()
    originals = {n: (bench / n).read_text() for n in ("episodes.csv", "summary.csv",
                                                      "summary.md")}
    for name, text in originals.items():
        (folder / name).write_text(text)
    _edit_cell(folder / "episodes.csv", 1, "offroad", "1")  # as the old flag might have had it
    _edit_cell(folder / "summary.csv", 1, "offroad_rate", "0.5")
    md = folder / "summary.md"
    md.write_text(md.read_text().replace("| 0 % | – |", "| 50 % | – |", 1))  # off road, arrived
    assert md.read_text() != originals["summary.md"]
    code, out, _ = _recheck(monkeypatch, capsys, folder)
    assert code == 0
    assert "1 episodes off the road rerun, 1 cleared" in out and "seed 2000" in out
    for name, text in originals.items():
        assert (folder / name).read_text() == text, name


def test_a_row_the_rerun_does_not_reproduce_leaves_the_folder_alone(bench, tmp_path, monkeypatch,
                                                                   capsys):
    folder = tmp_path / "tables"
    folder.mkdir()
    for name in ("episodes.csv", "summary.csv", "summary.md"):
        (folder / name).write_text((bench / name).read_text())
    _edit_cell(folder / "episodes.csv", 2, "offroad", "1")
    _edit_cell(folder / "episodes.csv", 2, "distance_m", "1")
    before = (folder / "episodes.csv").read_text()
    code, _, err = _recheck(monkeypatch, capsys, folder)
    assert code == 1 and "does not reproduce (distance_m" in err
    assert (folder / "episodes.csv").read_text() == before


def test_a_folder_without_a_table_is_refused_with_one_line(tmp_path, monkeypatch, capsys):
    code, _, err = _recheck(monkeypatch, capsys, tmp_path)
    assert code == 2 and err.strip() == f"recheck_offroad: {tmp_path} holds no episodes.csv"
