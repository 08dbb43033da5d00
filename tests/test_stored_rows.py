"""Stored tables after a default changed (`apf_highway.tools.stored_rows`): the rows a rerun
keeps seed its store, and the rows that ran with the old default say so."""

import csv
import json
from pathlib import Path

import pytest

from apf_highway.store import ResultsStore
from apf_highway.tools import stored_rows

STORED = Path(__file__).resolve().parents[1] / "docs" / "crossing_long" / "episodes.csv"


def _folder(tmp_path, controllers=("focal-relative", "idm-mobil"), seeds=(1000, 1001)) -> Path:
    """A results folder with the stored junction rows of `controllers` on `seeds`."""
    with STORED.open(newline="") as handle:
        rows = [r for r in csv.DictReader(handle) if r["controller"] in controllers
                and r["env"] == "intersection-v0" and int(r["seed"]) in seeds]
    folder = tmp_path / "table"
    folder.mkdir()
    with (folder / "episodes.csv").open("w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=list(rows[0]), lineterminator="\n")
        writer.writeheader()
        writer.writerows(rows)
    return folder


def _params(folder: Path) -> dict[str, dict]:
    with (folder / "episodes.csv").open(newline="") as handle:
        return {f"{r['controller']} {r['seed']}": json.loads(r["params"])
                for r in csv.DictReader(handle)}


def test_a_row_says_the_old_default_and_drops_the_new_one():
    row = {"params": '{"env.duration":25}'}
    assert json.loads(stored_rows.relabel_row(row, "routes.commit", False, True)["params"]) == {
        "env.duration": 25, "routes.commit": False}
    ran_new = {"params": '{"env.duration":25,"routes.commit":true}'}
    assert json.loads(stored_rows.relabel_row(ran_new, "routes.commit", False, True)[
        "params"]) == {"env.duration": 25}
    other = {"params": '{"routes.commit":0.5}'}
    assert stored_rows.relabel_row(other, "routes.commit", False, True) == other


def test_keep_seeds_a_store_with_every_row_but_the_dropped_ones(tmp_path):
    folder = _folder(tmp_path)
    assert stored_rows.main(["keep", str(folder), str(tmp_path / "out"), "--drop-controllers",
                             "focal-relative", "--drop-envs", "intersection-v0"]) == 0
    with ResultsStore(tmp_path / "out" / "results.sqlite", readonly=True) as store:
        rows = store.rows()
        done = store.done_keys()
    assert sorted((r["controller"], r["seed"]) for r in rows) == [("idm-mobil", 1000),
                                                                   ("idm-mobil", 1001)]
    assert len(done) == 2  # every metric filled: a bench skips them
    # steps rebuilt from the episode's time at intersection-v0's 15 Hz
    assert all(r["steps"] == round(r["sim_time_s"] * 15) for r in rows)


def test_relabel_marks_the_apf_rows_on_routes_and_rewrites_only_the_files_there(tmp_path):
    folder = _folder(tmp_path)
    (folder / "summary.csv").write_text("stale\n")
    assert stored_rows.main(["relabel", str(folder), "--key", "routes.commit", "--old",
                             "false"]) == 0
    params = _params(folder)
    assert params["focal-relative 1000"] == {"env.duration": 25, "routes.commit": False}
    assert params["idm-mobil 1000"] == {"env.duration": 25}  # not an APF row
    summary = (folder / "summary.csv").read_text()
    assert summary.startswith("controller,env") and "routes.commit" in summary
    assert sorted(p.name for p in folder.iterdir()) == ["episodes.csv", "summary.csv"]


@pytest.mark.parametrize("argv", [
    ["relabel", "no/such/folder", "--key", "routes.commit", "--old", "false"],
    ["relabel", "docs/crossing", "--key", "routes.commit", "--old", "true"],  # today's default
    ["relabel", "docs/crossing", "--key", "routes.no_such_key", "--old", "false"],
    ["keep", "no/such/folder", "out", "--drop-controllers", "focal-relative"],
])
def test_bad_input_is_one_line_and_exit_2(argv, capsys):
    assert stored_rows.main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith("stored_rows: ") and err.count("\n") == 1


def test_keep_refuses_an_existing_store(tmp_path):
    folder = _folder(tmp_path)
    out = tmp_path / "out"
    argv = ["keep", str(folder), str(out), "--drop-controllers", "focal-relative"]
    assert stored_rows.main(argv) == 0
    assert stored_rows.main(argv) == 2
