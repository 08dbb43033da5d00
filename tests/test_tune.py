"""`apf-highway tune`: the search space beside the parameters, suites, bad input, and a study
that survives kill -9 with no trial lost or repeated."""

from __future__ import annotations

import csv
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from apf_highway.errors import RunError, UsageError
from apf_highway.fields import SHAPES
from apf_highway.params import (
    FOCAL,
    all_keys,
    check_search_range,
    default_value,
    load_params_file,
    search_space,
)
from apf_highway.tune import (
    _exclusive,
    condition_name,
    load_suite,
    params_toml,
    studies_markdown,
    summarise_trial,
    trial_specs,
)

CLI = [sys.executable, "-m", "apf_highway.cli"]
TINY_SUITE = """description = "two short episodes"
no_more_collisions = true
[[part]]
envs = ["highway-fast-v0"]
seeds = "0:2"
[part.env]
duration = 3
"""
SHAPE_SIZES = {"circular": {"field.rho0_m"}, "centred-ellipse": {"field.centred_a_m",
                                                                 "field.centred_b_m"},
               **dict.fromkeys(FOCAL, {"field.d_safe_m", "field.b_m", "field.kv"})}


@pytest.mark.parametrize("shape", SHAPES)
def test_each_shape_searches_its_own_sizes_and_the_same_shared_parameters(shape):
    space = search_space(shape)
    sizes = {k for k in space if k in set().union(*SHAPE_SIZES.values())}
    assert sizes == SHAPE_SIZES[shape]
    shared = set(search_space("circular")) - SHAPE_SIZES["circular"]
    assert set(space) - sizes == shared
    assert "following.v_des_mps" in shared and "comfort.jerk_max_mps3" in shared


def test_every_declared_range_lies_inside_its_parameters_bounds_and_holds_the_default():
    for shape in SHAPES:
        for key, r in search_space(shape).items():
            assert check_search_range(key, r.low, r.high, r.log) == r
            assert r.low <= default_value(key) <= r.high  # trial 0, the defaults, is in it


@pytest.mark.parametrize("args, message", [
    (("field.kv", 0.5, 0.2), "must be below"),
    (("field.kv", -1.0, 1.0), "leaves the parameter's bounds"),
    (("field.kv", 0.0, 11.0), "leaves the parameter's bounds"),
    (("field.k_rep", 0.0, 2.0), "leaves the parameter's bounds"),  # strict: k_rep > 0
    (("field.kv", 0.0, 1.0, True), "log scale needs low > 0"),
    (("lanes.lane_change", 0.0, 1.0), "switch"),
    (("field.kv", "a", 1.0), "not a finite number"),
])
def test_a_bad_search_range_is_refused(args, message):
    with pytest.raises(UsageError, match=message):
        check_search_range(*args)


def test_the_packaged_suite_spans_the_driving_envs_on_tuning_seeds_only():
    suite = load_suite(None)
    keys = [key for key, _ in trial_specs(suite, "focal-relative", {})]
    assert len(keys) >= 30
    assert all(0 <= seed < 1000 for *_, seed in keys)
    conditions = {condition_name(env, density) if env != "highway-v0" else
                  f"highway-v0 d{density:g}" for _, env, density, _, _ in keys}
    assert {"highway-v0 d1", "highway-v0 d2", "highway-v0 d3", "merge-v0", "roundabout-v0",
            "intersection-v0", "exit-v0"} <= conditions


@pytest.mark.parametrize("text, message", [
    (TINY_SUITE.replace('"0:2"', '"998:1001"'), "seed 1000 is not a tuning seed"),
    ('description = "x"\n', "at least one [[part]]"),
    ("seedz = 1\n" + TINY_SUITE, "unknown key(s) seedz"),
    (TINY_SUITE.replace("[[part]]", "[[part]]\ncontrollers = [\"circular\"]"),
     "unknown key(s) controllers"),
    (TINY_SUITE + '[space]\n"field.kvv" = [0.0, 1.0]\n', "did you mean field.kv"),
    (TINY_SUITE + '[space]\n"field.kv" = [0.0, 20.0]\n', "leaves the parameter's bounds"),
    (TINY_SUITE + '[space]\n"field.kv" = [0.0, 1.0, "lin"]\n', "[low, high, \"log\"]"),
    ('no_more_collisions = "yes"\n' + TINY_SUITE.replace("no_more_collisions = true\n", ""),
     "must be true or false"),
])
def test_a_bad_suite_is_refused_with_one_line(tmp_path, text, message):
    path = tmp_path / "suite.toml"
    path.write_text(text)
    with pytest.raises(UsageError) as info:
        load_suite(path)
    assert message in str(info.value) and "\n" not in str(info.value)


@pytest.mark.parametrize("extra, message", [
    (["--trials", "0"], "--trials 0 must be an integer >= 1"),
    (["--trials", "-3"], "must be an integer >= 1"),
    (["--trials", "2", "--controller", "idm-mobil"], "only a field shape is tuned"),
    (["--trials", "2", "--set", "field.kv=0.3"], "both fixed"),
    (["--trials", "2", "--set", "field.kvv=0.3"], "did you mean field.kv"),
    (["--trials", "2", "--seed", "-1"], "--seed -1 must be"),
])
def test_bad_tune_input_exits_2_with_one_line_and_writes_nothing(tmp_path, capsys, extra,
                                                                  message):
    from apf_highway.cli import main

    (tmp_path / "suite.toml").write_text(TINY_SUITE)
    args = ["tune", str(tmp_path / "suite.toml"), "--controller", "focal-relative", *extra,
            "--out", str(tmp_path / "o")]
    if extra.count("--controller"):  # the later --controller wins in argparse
        args.remove("focal-relative")
        args.remove("--controller")
    assert main(args) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0], err
    assert not (tmp_path / "o").exists()


def test_one_tune_at_a_time_in_a_folder(tmp_path):
    with _exclusive(tmp_path / "tune.lock"), pytest.raises(RunError, match="another tune"), \
            _exclusive(tmp_path / "tune.lock"):
        pass


def test_a_params_file_of_values_reads_back_as_written(tmp_path):
    values = {"field.kv": 0.123456789, "following.a_max_mps2": 2.5,
              "comfort.lane_brake_ramp": True}
    (tmp_path / "p.toml").write_text(params_toml(values, "title"))
    assert load_params_file(tmp_path / "p.toml") == values
    assert set(values) <= set(all_keys())


def _trials(path):
    with open(path / "trials.csv", newline="") as fh:
        return list(csv.DictReader(fh))


def _tune(suite, out, trials, *extra):
    return subprocess.run([*CLI, "tune", str(suite), "--controller", "focal-relative",
                           "--trials", str(trials), "--workers", "1", "--quiet", *extra,
                           "--out", str(out)], capture_output=True, text=True, timeout=300)


@pytest.mark.episode
def test_a_tune_killed_mid_trial_resumes_with_no_trial_lost_or_repeated(tmp_path):
    suite = tmp_path / "suite.toml"
    suite.write_text(TINY_SUITE)
    whole = _tune(suite, tmp_path / "whole", 4)
    assert whole.returncode == 0, whole.stderr
    expected = _trials(tmp_path / "whole")
    assert [r["trial"] for r in expected] == ["0", "1", "2", "3"]
    assert all(r["state"] == "complete" for r in expected)
    # trial 0 is the defaults
    assert float(expected[0]["field.kv"]) == default_value("field.kv")

    cut = tmp_path / "cut"
    proc = subprocess.Popen([*CLI, "tune", str(suite), "--controller", "focal-relative",
                             "--trials", "4", "--workers", "1", "--quiet", "--out", str(cut)],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and not (
            (cut / "trials.csv").exists() and len(_trials(cut)) >= 2):
        time.sleep(0.05)
    proc.send_signal(signal.SIGKILL)  # during trial 1's episodes or trial 2's ask
    proc.wait(timeout=10)
    assert len(_trials(cut)) < 4, "the tune ended before it was killed"
    assert " of 4 | " in studies_markdown([cut]) and "4 of 4" not in studies_markdown([cut])
    again = _tune(suite, cut, 4)
    assert again.returncode == 0, again.stderr
    resumed = _trials(cut)
    columns = [c for c in expected[0] if c != "wall_s"]
    assert [[r[c] for c in columns] for r in resumed] == [[r[c] for c in columns]
                                                          for r in expected]
    # the study's best is what params.toml holds, and --params reads it
    best = max(expected, key=lambda r: float(r["score"]))
    written = load_params_file(cut / "params.toml")
    assert written["field.kv"] == pytest.approx(float(best["field.kv"]), rel=1e-5)
    # each complete trial carries its constraint, which Optuna's TPE reads
    import optuna

    study = optuna.load_study(study_name="apf-highway-tune",
                              storage=f"sqlite:///{cut / 'study.sqlite'}")
    assert all(set(t.constraints) == {"collisions"} for t in study.trials)
    # `report tune` reads the study: trial 0 against the best
    table = studies_markdown([cut]).splitlines()[2]
    assert table.startswith("| focal-relative | 4 of 4 | 2 | ")
    assert f"| {float(best['score']):.4f} | {best['trial']} |" in table
    # a rerun with the same --trials runs nothing; another seed is another study
    assert "0 trials run, 4 finished" in _tune(suite, cut, 4).stdout
    other = _tune(suite, cut, 5, "--seed", "1")
    assert other.returncode == 2 and "holds a study of another" in other.stderr


def test_a_trial_whose_values_break_a_relation_fails_and_the_study_goes_on(tmp_path, capsys):
    from apf_highway.cli import main

    # d_safe_m >= b_m is a relation of the focal ellipse: every trial here breaks it
    (tmp_path / "suite.toml").write_text(TINY_SUITE + '[space]\n"field.b_m" = [6.0, 8.0]\n')
    args = ["tune", str(tmp_path / "suite.toml"), "--controller", "focal-relative", "--trials",
            "2", "--set", "field.d_safe_m=5.5", "--out", str(tmp_path / "o")]
    assert main(args) == 0
    out, err = capsys.readouterr()
    assert "2 trials run, 2 finished" in out and "no complete trial" in out
    rows = _trials(tmp_path / "o")
    assert [r["state"] for r in rows] == ["fail", "fail"]
    assert err.count("invalid parameters: field.d_safe_m=5.5 < field.b_m=") == 2
    assert not (tmp_path / "o" / "params.toml").exists()


def test_with_no_more_collisions_the_best_trial_is_the_best_feasible_one():
    import optuna
    from optuna.distributions import FloatDistribution

    from apf_highway.tune import _best, trial_rows

    study = optuna.create_study(direction="maximize")
    study.set_user_attr("no_more_collisions", True)
    for number, (value, collisions) in enumerate(((0.5, 1), (0.9, 2), (0.7, 1))):
        study.set_user_attr(f"trial {number}", {"result": {"collisions": collisions}})
        study.add_trial(optuna.trial.create_trial(
            value=value, params={"field.kv": 0.1 * number},
            distributions={"field.kv": FloatDistribution(0.0, 1.0)}))
    assert _best(study) == (2, 0.7)  # trial 1 scores more with a collision more
    assert [r["feasible"] for r in trial_rows(study)] == [1, 0, 1]
    study.set_user_attr("no_more_collisions", False)
    assert _best(study) == (1, 0.9)


def test_a_trials_score_weighs_each_condition_the_same_whatever_its_episodes():
    def row(env, density, score):
        return {"env": env, "density": density, "score": score, "crashed": 0,
                "crashed_at_fault": 0, "arrived": 0}

    rows = [row("highway-v0", 1.0, 0.9)] + [row("exit-v0", 1.5, 0.5)] * 3
    result = summarise_trial(rows, failed=0)
    assert result.by_condition == {"exit-v0": 0.5, "highway-v0": 0.9}
    assert result.score == pytest.approx(0.7)  # not the episodes' mean, 0.6


def test_a_study_scored_by_the_episodes_mean_is_not_extended(tmp_path):
    import shutil

    import optuna

    from apf_highway.tune import check_objective

    study = optuna.create_study(direction="maximize")
    study.set_user_attr("trial 0", {"result": {"score": 0.7, "by_condition": {"a": 0.9,
                                                                              "b": 0.5}}})
    check_objective(study, tmp_path)  # the conditions' mean: today's objective
    study.set_user_attr("trial 1", {"result": {"score": 0.6, "by_condition": {"a": 0.9,
                                                                              "b": 0.5}}})
    with pytest.raises(UsageError, match="scored by its episodes' mean"):
        check_objective(study, tmp_path)
    # the constrained study kept as a record ran under the episodes' mean
    (tmp_path / "o").mkdir()
    record = Path(__file__).parents[1] / "docs/tune/earlier/constrained-focal-relative"
    shutil.copy(record / "study.sqlite", tmp_path / "o")
    result = subprocess.run(CLI + ["tune", "--controller", "focal-relative", "--trials", "41",
                                   "--out", str(tmp_path / "o")], capture_output=True, text=True)
    assert result.returncode == 2 and "earlier objective" in result.stderr, result.stderr
    assert len(result.stderr.strip().splitlines()) == 1
