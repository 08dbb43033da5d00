"""Reliability, round three: the hostile cases that fell short, one test (or row) each.

Bad input: exit 2, one line naming the value and what is allowed, no traceback, nothing
written. A failure that is not the user's (a locked store, a read-only disk, a cluster that
does not answer): exit 1 with one line naming it. SIGINT / SIGTERM: exit 130 in every phase,
finished rows kept.
"""

import json
import os
import signal
import sqlite3
import stat
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest
from test_bench import _fake_metrics

from apf_highway import bench, store
from apf_highway.bench import Experiment, load_experiment, parse_seeds
from apf_highway.cli import main
from apf_highway.errors import UsageError
from apf_highway.store import ResultsStore

CLI = [sys.executable, "-m", "apf_highway.cli"]
BIG = str(2**63)


def _refused(tmp_path, capsys, args, message, code=2):
    """main(args) exits `code` with one line holding `message`, no traceback, no OUT made."""
    result = main([a.replace("{tmp}", str(tmp_path)) for a in args])
    out, err = capsys.readouterr()
    assert result == code, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and message in lines[0], err
    assert "Traceback" not in out + err
    assert not (tmp_path / "o").exists()


REFUSED = [
    # 8: highway-env config values, by their types and the ranges the env can build
    (["episode", "--env-set", "lanes_count=0"], "lanes_count=0 is not allowed; allowed: an "
     "integer >= 1"),
    (["episode", "--env-set", "lanes_count=-1"], "lanes_count=-1 is not allowed"),
    (["episode", "--env-set", "lanes_count=2.5"], "lanes_count=2.5 is not allowed; allowed: an "
     "integer"),
    (["episode", "--env-set", "duration=0"], "duration=0 is not allowed; allowed: a number > 0"),
    (["episode", "--env-set", "duration=-1"], "duration=-1 is not allowed"),
    (["episode", "--env-set", "vehicles_count=-5"], "vehicles_count=-5 is not allowed"),
    (["episode", "--env-set", "policy_frequency=0"], "policy_frequency=0 is not allowed"),
    (["episode", "--env-set", "policy_frequency=2"], "must divide simulation_frequency=5"),
    (["episode", "--env", "exit-v0", "--env-set", "lanes_count=1"], "allowed: an integer >= 2"),
    (["episode", "--env-set", "initial_lane_id=3"], "allowed: 0 to 2 (lanes_count=3)"),
    (["episode", "--env-set", "other_vehicles_type='no.Such'"], "names no class that imports"),
    (["bench", "--env-set", "lanes_count=0", "--seeds", "0:1", "--out", "{tmp}/o"],
     "lanes_count=0 is not allowed"),  # was stored as failed and retried at every rerun
    # 9: seeds past SQLite's integer
    (["bench", "--seeds", BIG, "--out", "{tmp}/o"], "past 9223372036854775807"),
    (["bench", "--seeds", f"0:{10**20}", "--out", "{tmp}/o"], "at most 1000000"),
    (["episode", "--seed", BIG], "must be >= 0 and <= 9223372036854775807"),
    # 10: a sweep naming one value twice
    (["bench", "--set", "field.kv=0.2,0.20", "--seeds", "0:1", "--out", "{tmp}/o"],
     "--set field.kv repeats the value 0.2"),
    # 11: video's controllers
    (["video", "--controllers", "", "--out", "{tmp}/o"], "names no controller"),
    (["video", "--controllers", "focal-relative,focal-relative", "--out", "{tmp}/o"],
     "--controllers repeats focal-relative"),
    # 12: a TOML nested 5000 deep (experiment, scenario file, --env-set value)
    (["bench", "{tmp}/deep.toml", "--out", "{tmp}/o"], "malformed experiment file"),
    (["paper", "--experiment", "{tmp}/deep.toml", "--out", "{tmp}/o"], "malformed scenario"),
    (["episode", "--env-set", "lanes_count=" + "[" * 5000], "must be like its default"),
    # 16: --out naming a dangling symlink, or inside a file
    (["bench", "--seeds", "0:1", "--out", "{tmp}/dangling"], "is a symlink to"),
    (["video", "--out", "{tmp}/dangling"], "is a symlink to"),
    (["paper", "--out", "{tmp}/afile/o"], "which is a file"),
]


@pytest.mark.parametrize("args, message", REFUSED)
def test_bad_input_is_refused_in_one_line(tmp_path, capsys, args, message):
    (tmp_path / "deep.toml").write_text("x = " + "[" * 5000 + "]" * 5000 + "\n")
    (tmp_path / "dangling").symlink_to(tmp_path / "nowhere")
    (tmp_path / "afile").write_text("")
    _refused(tmp_path, capsys, args, message)
    assert not (tmp_path / "nowhere").exists()


# 1: the repeated-seed check is linear (timed by experiments/timing/measure_refusals.py: a test
# asserts no time)
def test_a_million_seeds_with_a_bad_baseline_are_refused_before_anything_runs(tmp_path):
    result = subprocess.run(CLI + ["bench", "--seeds", "0:1000000", "--baseline", "nope",
                                   "--out", str(tmp_path / "o")],
                            capture_output=True, text=True, timeout=120)
    assert result.returncode == 2 and "--baseline 'nope'" in result.stderr
    assert not (tmp_path / "o").exists()


def test_the_repeated_seed_check_names_repeats_among_many():
    seeds = ",".join(map(str, [*range(40_000), 17]))
    with pytest.raises(UsageError, match="seeds repeats 17$"):
        load_experiment(None, {"seeds": seeds, "controllers": "focal-relative"})
    assert len(parse_seeds("0:1000000")) == 1_000_000


# 2: episode --json when the ego crashes (numpy bools)
@pytest.mark.episode
def test_episode_json_holds_plain_values_when_the_ego_crashes(capsys):
    code = main(["episode", "--env", "highway-v0", "--controller", "idm-mobil", "--seed",
                 "1011", "--density", "3", "--json"])  # a crash at 0.3 s (docs/highway)
    out, err = capsys.readouterr()
    assert code == 0, err
    data = json.loads(out)
    assert data["crashed"] is True and isinstance(data["crashed_head_on"], bool)


# 3, 17: compare reads without writing, and says why there is nothing to compare
def test_compare_on_an_empty_file_writes_nothing(tmp_path, capsys):
    (tmp_path / "results.sqlite").write_bytes(b"")
    _refused(tmp_path, capsys, ["compare", str(tmp_path)], "is not an apf-highway results store")
    assert (tmp_path / "results.sqlite").stat().st_size == 0


def _stored(tmp_path, controllers, params=None):
    """A results store of fake episodes (seeds 0-3) of `controllers` [with params]."""
    with ResultsStore(tmp_path / "results.sqlite") as s:
        for c in controllers:
            for seed in range(4):
                s.record((c, "highway-fast-v0", 1.0, params or "{}", seed), _fake_metrics(seed))


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes into a read-only folder anyway")
def test_compare_reads_a_store_in_a_read_only_folder(tmp_path, capsys):
    _stored(tmp_path, ["focal-relative", "centred-ellipse"])
    tmp_path.chmod(0o555)
    try:
        assert main(["compare", str(tmp_path)]) == 0
    finally:
        tmp_path.chmod(0o755)


def test_compare_opens_the_store_read_only(tmp_path, capsys):
    _stored(tmp_path, ["focal-relative", "centred-ellipse"])
    before = (tmp_path / "results.sqlite").read_bytes()
    reader = ResultsStore(tmp_path / "results.sqlite", readonly=True)
    with pytest.raises(sqlite3.OperationalError, match="readonly"):
        reader.db.execute("CREATE TABLE x (y)")
    reader.close()
    assert main(["compare", str(tmp_path)]) == 0
    assert (tmp_path / "results.sqlite").read_bytes() == before
    assert "focal-relative" in capsys.readouterr().out


@pytest.mark.parametrize("controllers, params, baseline, message", [
    (["focal-relative"], None, "focal-relative", "only focal-relative ran"),
    (["focal-relative"], None, "circular", "did not run in {tmp}; ran: focal-relative"),
    (["focal-relative", "circular"], None, "centred-ellipse", "ran: circular, focal-relative"),
])
def test_compare_names_what_did_run(tmp_path, capsys, controllers, params, baseline, message):
    _stored(tmp_path, controllers, params)
    _refused(tmp_path, capsys, ["compare", str(tmp_path), "--baseline", baseline],
             message.replace("{tmp}", str(tmp_path)))


def test_compare_says_when_the_baseline_ran_only_with_other_params(tmp_path, capsys):
    with ResultsStore(tmp_path / "results.sqlite") as s:
        for seed in range(4):
            s.record(("focal-relative", "highway-fast-v0", 1.0, "{}", seed), _fake_metrics(seed))
            s.record(("centred-ellipse", "highway-fast-v0", 1.0, '{"field.kv":0.2}', seed),
                     _fake_metrics(seed))
    _refused(tmp_path, capsys, ["compare", str(tmp_path)], "ran the env, density, params and "
             "seeds that centred-ellipse ran")


# 4, 7: a locked store is named as locked; a signal ends the wait at once
def _lock(path):
    holder = sqlite3.connect(path, isolation_level=None)
    holder.execute("BEGIN EXCLUSIVE")
    return holder


@pytest.mark.parametrize("command", ["bench", "compare"])
def test_a_locked_store_is_named_as_locked(tmp_path, capsys, monkeypatch, command):
    _stored(tmp_path, ["focal-relative", "centred-ellipse"])
    monkeypatch.setattr(store, "LOCK_WAIT_S", 0.3)
    holder = _lock(tmp_path / "results.sqlite")
    try:
        args = (["bench", "--controllers", "focal-relative", "--seeds", "0:1", "--out",
                 str(tmp_path)] if command == "bench" else ["compare", str(tmp_path)])
        assert main(args) == 1
        err = capsys.readouterr().err
        assert err.strip().splitlines() == [
            f"apf-highway: error: {tmp_path / 'results.sqlite'} is locked by another process "
            "(waited 0 s); let it finish or use another --out"]
    finally:
        holder.close()


def test_a_signal_ends_the_wait_on_a_locked_store(tmp_path):
    _stored(tmp_path, ["focal-relative"])
    holder = _lock(tmp_path / "results.sqlite")
    try:
        proc = subprocess.Popen(CLI + ["compare", str(tmp_path)], stderr=subprocess.PIPE,
                                text=True)
        time.sleep(2.0 + _python_start_s())  # the CLI is waiting for the lock by now
        sent = time.monotonic()
        proc.send_signal(signal.SIGTERM)
        _, err = proc.communicate(timeout=20)
        assert time.monotonic() - sent < 2.0
        assert proc.returncode == 130 and "Traceback" not in err, err
    finally:
        holder.close()


# 5: a Ray address that does not answer
def test_an_unanswering_ray_address_is_one_line_and_writes_nothing(tmp_path, capsys):
    start = time.monotonic()
    result = main(["bench", "--backend", "ray", "--ray-address", "127.0.0.1:1", "--seeds", "0:1",
                   "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert result == 1 and time.monotonic() - start < 10
    assert err.strip().splitlines() == [
        "apf-highway: error: --ray-address 127.0.0.1:1: the Ray cluster does not answer "
        "(Connection refused within 5 s); start it (ray start --head) or drop --ray-address"]
    assert not (tmp_path / "o").exists()


def test_a_ray_address_that_is_no_address_is_bad_input(tmp_path, capsys):
    _refused(tmp_path, capsys, ["bench", "--backend", "ray", "--ray-address", "somewhere",
                                "--seeds", "0:1", "--out", str(tmp_path / "o")],
             "is not host:port")


# 6, 13: the observation and the driver's interface
@pytest.mark.parametrize("row, column, value", [(1, 3, np.nan), (1, 1, np.inf), (1, 0, np.nan),
                                                (0, 4, np.nan)])
def test_a_non_finite_value_in_a_present_row_is_refused(row, column, value):
    from apf_highway.controller import APFController
    from apf_highway.highway import staged_scene
    from apf_highway.scene import ObservationError

    env, obs = staged_scene("highway-fast-v0", (1, 100.0, 25.0), [(1, 108.0, 10.0)])
    driver = APFController("focal-relative")
    driver.reset(env)
    assert driver.act(obs)[0] < -0.9  # a car 8 m ahead, 15 m/s slower: full braking
    bad = np.array(obs, dtype=float)
    bad[row, column] = value
    with pytest.raises(ObservationError, match="must be finite"):
        driver.act(bad)
    absent = np.array(obs, dtype=float)
    absent[-1] = [0.0, np.nan, np.nan, np.nan, np.nan, 1.0, 0.0]  # an absent row: not a car
    driver.act(absent)
    env.close()


def test_act_before_reset_says_so():
    from apf_highway.controller import APFController

    with pytest.raises(RuntimeError, match=r"act\(\) before reset\(env\)"):
        APFController("focal-relative").act(np.zeros((15, 7)))


# 14: controller_config checks the policy frequency its docstring promises
@pytest.mark.parametrize("hz, message", [(0, "must be an integer >= 1"),
                                         (-3, "must be an integer >= 1"),
                                         (7, "must divide highway-v0's simulation frequency 15"),
                                         (2.5, "must be an integer >= 1")])
def test_controller_config_refuses_a_bad_policy_frequency(hz, message):
    from apf_highway.highway import controller_config

    with pytest.raises(UsageError, match=message):
        controller_config(policy_frequency=hz, env_id="highway-v0")
    assert controller_config(policy_frequency=5, env_id="highway-v0")["policy_frequency"] == 5


# 10: experiment identity
def _key_params(sets: dict) -> list[str]:
    exp, _ = load_experiment(None, {"set": sets or None, "seeds": "0:1",
                                    "controllers": "focal-relative"})
    return [key[3] for key, _ in exp.specs()]


def test_minus_zero_is_zero_and_a_default_value_is_no_override():
    assert _key_params({"field.kv": "-0"}) == _key_params({"field.kv": "0"}) == [
        '{"field.kv":0.0}']
    assert _key_params({"field.kv": "0.4"}) == _key_params({}) == ["{}"]
    assert _fingerprint({"field.kv": "0.4"}) == _fingerprint({})


def _fingerprint(sets):
    exp, _ = load_experiment(None, {"set": sets or None, "seeds": "0:1"})
    return exp.fingerprint()


def test_a_sweep_through_the_default_plots_it_at_the_default(tmp_path, monkeypatch):
    monkeypatch.setattr(bench, "_run_one", lambda item: (item[0], _fake_metrics(item[1].seed),
                                                         None))
    exp, _ = load_experiment(None, {"set": {"field.kv": "0,0.4"}, "seeds": "0:3",
                                    "controllers": "focal-relative"})
    bench.run_bench(exp, tmp_path, workers=1, quiet=True)
    assert (tmp_path / "sweep_field_kv.png").stat().st_size > 1000
    with ResultsStore(tmp_path / "results.sqlite", readonly=True) as s:
        assert {r["params"] for r in s.rows()} == {"{}", '{"field.kv":0.0}'}


# 15: every output file gets the mode of a new file
def test_videos_get_the_mode_of_a_new_file(tmp_path):
    from apf_highway.video import write_video

    old = os.umask(0o022)
    try:
        write_video(tmp_path / "clip.gif", [np.zeros((8, 8, 3), dtype=np.uint8)] * 2, fps=5)
    finally:
        os.umask(old)
    assert stat.S_IMODE((tmp_path / "clip.gif").stat().st_mode) == 0o644


# 7: signals in every phase
def _python_start_s() -> float:
    """How long this machine's Python takes to start and import the signal handler's module
    [s] (the window before the CLI can handle a signal belongs to the interpreter)."""
    start = time.monotonic()
    subprocess.run([sys.executable, "-c", "import apf_highway.console"], check=True)
    return time.monotonic() - start


SCRIPT = Path(sys.executable).parent / "apf-highway"


@pytest.mark.skipif(not SCRIPT.exists(), reason="the console script is not installed here")
@pytest.mark.parametrize("after_s", [0.05, 0.3, 1.0])
def test_sigint_while_the_cli_starts_is_exit_130_without_a_traceback(after_s):
    delay = _python_start_s() + after_s
    # highway-v0's 40 s episode lasts seconds: the command is still running at the signal
    proc = subprocess.Popen([str(SCRIPT), "episode", "--env", "highway-v0", "--seed", "1000"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    time.sleep(delay)
    assert proc.poll() is None, "the command ended before the signal: nothing was tested"
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130 and "Traceback" not in err, err


EXPORT_SIGNAL = textwrap.dedent("""
    import os, signal, sys
    sys.path.insert(0, {tests!r})
    from test_bench import _fake_metrics
    from apf_highway import bench, exports
    from apf_highway.cli import main

    bench._run_one = lambda item: (item[0], _fake_metrics(item[1].seed), None)
    real = exports.write_exports

    def write_exports(*args, **kwargs):  # the signal lands as the exports begin
        os.kill(os.getpid(), signal.SIG{name})
        return real(*args, **kwargs)

    exports.write_exports = write_exports
    sys.exit(main(["bench", "--controllers", "focal-relative", "--seeds", "0:3",
                   "--workers", "1", "--quiet", "--out", {out!r}]))
""")


@pytest.mark.parametrize("name", ["TERM", "INT"])
def test_a_signal_during_the_exports_is_exit_130_with_the_rows_kept(tmp_path, name):
    script = EXPORT_SIGNAL.format(tests=os.path.dirname(__file__), name=name,
                                  out=str(tmp_path / "o"))
    result = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                            timeout=120)
    assert result.returncode == 130, result.stderr
    assert "finished episodes are kept" in result.stderr and "Traceback" not in result.stderr
    rows = sqlite3.connect(tmp_path / "o" / "results.sqlite").execute(
        "SELECT count(*) FROM episodes").fetchone()[0]
    assert rows == 3 and not (tmp_path / "o" / "summary.csv").exists()


def test_a_signal_while_a_row_is_written_waits_for_the_row(tmp_path, monkeypatch):
    """Inside `signals.held()` a signal is noted and raised once the block ends."""
    from apf_highway import signals

    signals.install()
    signals.release()
    with pytest.raises(KeyboardInterrupt), signals.held():
        os.kill(os.getpid(), signal.SIGTERM)
        time.sleep(0.05)
        finished = True
    assert finished


def test_experiments_of_one_episode_per_row():
    """`--set field.kv=0.4` (the default) with a sweep of it twice is refused, not run twice."""
    with pytest.raises(UsageError, match="repeats the value 0.4"):
        load_experiment(None, {"set": {"field.kv": "0.4,0.40"}})
    assert Experiment(seeds=(0,)).size() == 5


def test_an_error_an_interrupt_turned_into_is_still_exit_130(monkeypatch, capsys):
    """A signal that cuts a C extension's module initialisation comes out as `ImportError:
    initialization failed`: after a signal, any error is the interrupt (exit 130, one line); an
    error with no signal before it stays exit 1."""
    from types import SimpleNamespace

    from apf_highway import cli, signals

    def cut_import(_args):
        try:
            signals._handler(signal.SIGINT, None)
        except KeyboardInterrupt:
            raise ImportError("initialization failed") from None

    def failing(_args):
        raise ImportError("initialization failed")

    for command, code in ((failing, 1), (cut_import, 130)):
        signals.install()
        monkeypatch.setattr(cli, "build_parser", lambda c=command: SimpleNamespace(
            parse_args=lambda _argv, c=c: SimpleNamespace(func=c)))
        assert cli.main([]) == code
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and ("interrupted" in err) == (code == 130)
