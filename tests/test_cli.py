"""The CLI as a user runs it (subprocess): bad input -> exit 2, one line, no traceback."""

import json
import sqlite3
import subprocess
import sys

import pytest

CLI = [sys.executable, "-m", "apf_highway.cli"]


def run(args, cwd=None):
    return subprocess.run(CLI + args, capture_output=True, text=True, timeout=120, cwd=cwd)


BAD_INPUTS = [
    (["episode", "--controller", "nope"], "unknown controller 'nope'; valid: circular"),
    (["episode", "--env", "nope-v0"], "unknown env 'nope-v0'; valid: exit-v0, exit-v1, "
     "highway-v0"),
    (["episode", "--env", "parking-v0"], "env 'parking-v0' cannot be driven here: a parking lot"),
    (["episode", "--env", "lane-keeping-v0"], "'lane-keeping-v0' cannot be driven here: one car"),
    (["bench", "--env", "parking-parked-v0", "--seeds", "0:1", "--out", "{tmp}/o"],
     "'parking-parked-v0' cannot be driven here: a parking lot"),
    (["episode", "--set", "field.kvv=1"], "did you mean field.kv?"),
    (["episode", "--set", "field.kv=-1"], "field.kv=-1.0 is out of range; allowed: >= 0"),
    (["episode", "--set", "field.b_m=abc"], "field.b_m='abc' is not a number"),
    (["episode", "--set", "field.kv"], "is not key=value"),
    (["episode", "--density", "0"], "--density 0.0 must be a finite number > 0"),
    (["episode", "--seed", "-1"], "--seed -1 must be >= 0"),
    (["episode", "--seed", "x"], "invalid int value: 'x'"),
    (["bench", "--seeds", "5:5", "--out", "{tmp}/o"], "--seeds '5:5' is empty"),
    (["bench", "--seeds", "9:3", "--out", "{tmp}/o"], "--seeds '9:3' is empty"),
    (["bench", "{tmp}/missing.toml", "--out", "{tmp}/o"], "cannot read experiment file"),
    (["bench", "{tmp}/bad.toml", "--out", "{tmp}/o"], "malformed experiment file"),
    (["bench", "{tmp}/typo.toml", "--out", "{tmp}/o"], "unknown key(s) seedz"),
    (["bench", "--controllers", "focal,idm-mobil", "--out", "{tmp}/o"],
     "unknown controller 'focal'"),
    (["bench", "--set", "field.b_m=1,-2", "--out", "{tmp}/o"], "field.b_m=-2.0 is out of range"),
    (["bench", "--density", "-1", "--out", "{tmp}/o"], "must be a finite number > 0"),
    (["bench", "--seeds", "0:1"], "the following arguments are required: --out"),
    (["bench", "{tmp}/workers.toml", "--out", "{tmp}/o"], "workers 'two' must be an integer"),
    (["bench", "{tmp}/settable.toml", "--out", "{tmp}/o"], "'set' must be a table"),
    (["bench", "--workers", "0", "--seeds", "0:1", "--out", "{tmp}/o"], "workers 0 must be"),
    (["video", "--controllers", "focal-relative,nope", "--out", "{tmp}/v"],
     "unknown controller 'nope'"),
    (["paper", "--experiment", "{tmp}/bad.toml", "--out", "{tmp}/p"],
     "malformed scenario file"),
    (["nothing"], "invalid choice: 'nothing'"),
    (["episode", "--env-set", "lanes_cout=3"], "unknown highway-fast-v0 config key 'lanes_cout'; "
     "did you mean 'lanes_count'?"),
    (["episode", "--env-set", "observation=x"], "env config key 'observation' cannot be set"),
    (["episode", "--env-set", "lanes_count=many"], "lanes_count='many' must be like its default"),
    (["episode", "--env-set", "lanes_count"], "--env-set 'lanes_count' is not key=value"),
    (["bench", "--env-set", "duration=true", "--seeds", "0:1", "--out", "{tmp}/o"],
     "duration=True must be like its default"),
    (["bench", "{tmp}/envtable.toml", "--out", "{tmp}/o"], "unknown highway-fast-v0 config key"),
    (["episode", "--video", "{tmp}/clip.txt"], "--video"),
    (["bench", "--density", "inf", "--seeds", "0:1", "--out", "{tmp}/o"], "finite number > 0"),
    (["bench", "{tmp}/intseeds.toml", "--out", "{tmp}/o"], "must be \"A:B\" or a list"),
    (["bench", "{tmp}/binary.toml", "--out", "{tmp}/o"], "malformed experiment file"),
    (["bench", "{tmp}/truedensity.toml", "--out", "{tmp}/o"], "density True is not a number"),
    (["bench", "{tmp}/setsweep.toml", "--out", "{tmp}/o"], "both set and swept"),
    (["bench", "--seeds", "0:1", "--out", "{tmp}/afile"], "is a file, not a folder"),
    (["bench", "--seeds", "0:1", "--out", ""], "names no folder"),
    (["bench", "--seeds", "0:1", "--set", "field.kv=0.1", "--set", "field.kv=0.2", "--out",
      "{tmp}/o"], "--set field.kv is given twice"),
    (["bench", "--seeds", "1,1", "--out", "{tmp}/o"], "seeds repeats 1"),
    (["bench", "--controllers", ",", "--seeds", "0:1", "--out", "{tmp}/o"],
     "controllers is empty"),
    (["bench", "--seeds", "0:1", "--ray-address", "x:1", "--out", "{tmp}/o"],
     "--ray-address needs --backend ray"),
    (["bench", "--env", "roundabout-v0", "--density", "1", "--seeds", "0:1", "--out", "{tmp}/o"],
     "roundabout-v0 has no vehicles_density"),
    (["bench", "--seeds", "0:10000000000", "--out", "{tmp}/o"], "at most 1000000"),
    (["bench", "--seeds", "0:1", "--out", "{tmp}/foreign"], "holds another program's tables"),
    (["video", "--seed", "-1", "--out", "{tmp}/v"], "--seed -1 must be >= 0"),
    (["compare", "{tmp}/missing.csv"], "cannot read episodes from"),
    (["compare", "{tmp}/bad.toml"], "has no episode rows"),
    (["compare", "{tmp}/afile", "--baseline", "nope"], "unknown controller 'nope'"),
    (["bench", "--controllers", "focal-relative", "--baseline", "circular", "--seeds", "0:1",
      "--out", "{tmp}/o"], "--baseline 'circular' is not among the controllers"),
    (["paper", "--experiment", "{tmp}/dt0.toml", "--out", "{tmp}/p"], "dt = 0 must be a number"),
    (["paper", "--experiment", "{tmp}/robotkey.toml", "--out", "{tmp}/p"],
     "unknown [robot] key(s) speed"),
    (["paper", "--experiment", "{tmp}/shape.toml", "--out", "{tmp}/p"], "unknown shape 'oval'"),
    (["paper", "--experiment", "{tmp}/nofigure.toml", "--out", "{tmp}/p"], "no [[figure]]"),
    (["episode", "--params", "{tmp}/missing.toml"], "cannot read params file"),
    (["episode", "--params", "{tmp}/bad.toml"], "malformed params file"),
    (["bench", "--params", "{tmp}/paramtypo.toml", "--seeds", "0:1", "--out", "{tmp}/o"],
     "unknown parameter 'following.a_maxx_mps2'; did you mean following.a_max_mps2?"),
    (["video", "--params", "{tmp}/paramlist.toml", "--out", "{tmp}/v"],
     "following.a_max_mps2 must be one value"),
    (["bench", "{tmp}/paramsnumber.toml", "--out", "{tmp}/o"], "params = 5 must be a params "
     "file's path"),
    (["episode", "--params", "{tmp}/paramvalue.toml"], "comfort.lane_brake_ramp='sometimes' is "
     "not a boolean"),
]


@pytest.mark.parametrize("args, message", BAD_INPUTS)
def test_bad_input_exits_2_with_one_line(tmp_path, capsys, args, message):
    """In-process: `main` is what the console script calls."""
    from apf_highway.cli import main

    (tmp_path / "bad.toml").write_text("this is = = not toml")
    (tmp_path / "typo.toml").write_text('seedz = "0:3"\n')
    (tmp_path / "workers.toml").write_text('workers = "two"\nseeds = "0:1"\n')
    (tmp_path / "settable.toml").write_text('set = 5\n')
    (tmp_path / "envtable.toml").write_text('seeds = "0:1"\n[env]\nlanse_count = 3\n')
    (tmp_path / "intseeds.toml").write_text("seeds = 1000\n")
    (tmp_path / "binary.toml").write_bytes(bytes(range(256)))
    (tmp_path / "truedensity.toml").write_text('seeds = "0:1"\ndensities = [true]\n')
    (tmp_path / "setsweep.toml").write_text(
        'seeds = "0:1"\n[set]\n"field.kv" = 0.2\n[sweep]\n"field.kv" = [0.1, 0.3]\n')
    (tmp_path / "paramsnumber.toml").write_text('params = 5\nseeds = "0:1"\n')
    (tmp_path / "paramtypo.toml").write_text("[following]\na_maxx_mps2 = 2\n")
    (tmp_path / "paramlist.toml").write_text("following.a_max_mps2 = [2, 3]\n")
    (tmp_path / "paramvalue.toml").write_text('"comfort.lane_brake_ramp" = "sometimes"\n')
    (tmp_path / "afile").write_text("")
    (tmp_path / "foreign").mkdir()
    sqlite3.connect(tmp_path / "foreign" / "results.sqlite").execute("CREATE TABLE t (x)")
    scene = 'start = [0.0, 0.0]\ngoal = [10.0, 0.0]\n'
    figure = ('[[figure]]\nid = "f"\ntitle = "t"\nobstacles = []\n'
              'variants = [{label = "a", shape = "%s"}]\n')
    (tmp_path / "dt0.toml").write_text(scene + "[robot]\ndt = 0\n" + figure % "circular")
    (tmp_path / "robotkey.toml").write_text(scene + "[robot]\nspeed = 1\n"
                                            + figure % "circular")
    (tmp_path / "shape.toml").write_text(scene + figure % "oval")
    (tmp_path / "nofigure.toml").write_text(scene)
    code = main([a.replace("{tmp}", str(tmp_path)) for a in args])
    out, err = capsys.readouterr()
    assert code == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert message in lines[0]
    assert "Traceback" not in err + out
    assert not (tmp_path / "o").exists()  # nothing was written
    assert not (tmp_path / "p").exists()
    if (tmp_path / "foreign" / "results.sqlite").exists():  # another program's file untouched
        tables = sqlite3.connect(tmp_path / "foreign" / "results.sqlite").execute(
            "SELECT name FROM sqlite_master").fetchall()
        assert tables == [("t",)]


def test_the_console_script_reports_bad_input_in_one_line_too():
    result = run(["episode", "--controller", "nope"])
    assert result.returncode == 2
    assert result.stderr.strip().splitlines() == [
        "apf-highway: error: unknown controller 'nope'; valid: circular, centred-ellipse, "
        "focal-obstacle, focal-relative, idm-mobil, sb3-dqn, or pkg.module:attr for your own "
        "driver"]


def test_a_params_file_sets_what_set_would_and_set_goes_on_top(tmp_path, capsys):
    from apf_highway.cli import main

    file = tmp_path / "mine.toml"
    file.write_text('"comfort.lane_brake_ramp" = true\n[field]\nkv = 0.3\n\n'
                    '[following]\na_max_mps2 = 2.0\n')
    argv = ["episode", "--env", "highway-fast-v0", "--seed", "3", "--json",
            "--env-set", "duration=2"]
    assert main([*argv, "--params", str(file), "--set", "field.kv=0.5"]) == 0
    with_file = json.loads(capsys.readouterr().out)
    assert with_file["params"] == {"field.kv": "0.5", "following.a_max_mps2": 2.0,
                                   "comfort.lane_brake_ramp": True}
    assert main([*argv, "--set", "field.kv=0.5", "--set", "following.a_max_mps2=2",
                 "--set", "comfort.lane_brake_ramp=true"]) == 0
    with_set = json.loads(capsys.readouterr().out)
    drop = {"params", "controller_us", "env_step_us"}
    assert {k: v for k, v in with_file.items() if k not in drop} == {
        k: v for k, v in with_set.items() if k not in drop}


def test_episode_json_is_one_object():
    result = run(["episode", "--env", "highway-fast-v0", "--controller", "focal-relative",
                  "--seed", "2010", "--json", "--set", "field.kv=0.2"])
    assert result.returncode == 0, result.stderr
    data = json.loads(result.stdout)
    assert data["controller"] == "focal-relative" and data["params"] == {"field.kv": "0.2"}
    for key in ("crashed", "offroad", "mean_speed_mps", "min_ttc_s", "controller_us",
                "env_step_us"):
        assert key in data


def test_help_of_every_subcommand():
    for sub in ("episode", "bench", "tune", "compare", "report", "paper", "video"):
        result = run([sub, "--help"])
        assert result.returncode == 0 and "usage" in result.stdout


@pytest.mark.episode
def test_interrupted_bench_keeps_finished_rows_and_resumes(tmp_path):
    import signal
    import sqlite3
    import time

    args = ["bench", "--env", "highway-fast-v0", "--controllers", "focal-relative",
            "--seeds", "2060:2072", "--workers", "1", "--out", str(tmp_path)]
    proc = subprocess.Popen(CLI + args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    db = tmp_path / "results.sqlite"
    deadline = time.monotonic() + 60
    def finished() -> int:  # 0 while the store or its table is still being made
        try:
            return sqlite3.connect(db).execute("SELECT count(*) FROM episodes").fetchone()[0]
        except sqlite3.OperationalError:
            return 0

    while time.monotonic() < deadline:  # wait for the first finished episode
        if db.exists() and finished() >= 1:
            break
        time.sleep(0.2)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130 and "finished episodes are kept" in err, (
        f"exit {proc.returncode}; stderr ends: {err[-2000:]}")
    kept = sqlite3.connect(db).execute("SELECT count(*) FROM episodes").fetchone()[0]
    assert 1 <= kept < 12
    result = run(args + ["--quiet"])
    assert result.returncode == 0
    assert f"{12 - kept} episodes run, {kept} already done" in result.stdout
    assert sqlite3.connect(db).execute("SELECT count(*) FROM episodes").fetchone()[0] == 12


def _children(pid: int) -> set[int]:
    """Processes whose parent is `pid` (Linux /proc)."""
    from pathlib import Path

    out = set()
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == pid:
            out.add(int(stat.parent.name))
    return out


def _alive(pid: int) -> bool:
    from pathlib import Path

    try:  # a zombie (state Z) has ended; only its exit status is left
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


@pytest.mark.episode
def test_a_killed_bench_leaves_no_worker_behind(tmp_path):
    import signal
    import time

    args = ["bench", "--env", "highway-fast-v0", "--controllers", "focal-relative",
            "--seeds", "2060:2072", "--workers", "2", "--quiet", "--out", str(tmp_path)]
    proc = subprocess.Popen(CLI + args, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 60
    workers: set[int] = set()
    while time.monotonic() < deadline and len(workers) < 2:
        workers = _children(proc.pid)
        time.sleep(0.2)
    assert len(workers) >= 2, "the pool's workers did not start"
    time.sleep(1.0)  # the workers are busy with episodes
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=10)
    deadline = time.monotonic() + 5
    while time.monotonic() < deadline and any(_alive(w) for w in workers):
        time.sleep(0.1)
    assert not [w for w in workers if _alive(w)]


def test_compare_reads_the_stored_benchmark_and_pairs_by_seed(tmp_path, capsys):
    from pathlib import Path

    from apf_highway.cli import main

    stored = Path(__file__).parents[1] / "docs" / "highway" / "episodes.csv"
    assert main(["compare", str(stored), "--baseline", "idm-mobil", "--out", str(tmp_path)]) == 0
    table = capsys.readouterr().out
    assert "| focal-relative | idm-mobil | highway-v0 | 1 | {} | mean_speed_mps | 100 |" in table
    # 4 shapes x 2 densities x 16 metrics: compare.CONTINUOUS + EVENTS, all in the stored CSV,
    # less the three that do not apply to highway-v0 (arrived, crashed_head_on, overtook)
    assert (tmp_path / "compare.csv").read_text().count("\n") == 1 + 4 * 2 * 16
    assert ",arrived," not in (tmp_path / "compare.csv").read_text()
    assert main(["compare", str(stored), "--baseline", "circular"]) == 0
    assert main(["compare", str(tmp_path), "--baseline", "circular"]) == 2  # no results.sqlite
