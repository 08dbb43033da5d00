"""Bench: seeds, grid expansion, intervals, store resume, failed episodes, exports."""

import csv
from pathlib import Path

import pytest

from apf_highway import bench
from apf_highway.bench import Experiment, load_experiment, parse_seeds
from apf_highway.errors import UsageError
from apf_highway.exports import EPISODE_COLUMNS, SUMMARY_COLUMNS
from apf_highway.metrics import EpisodeMetrics
from apf_highway.stats import mean_interval, wilson_interval
from apf_highway.store import ResultsStore


def test_parse_seeds():
    assert parse_seeds("3:6") == (3, 4, 5)
    assert parse_seeds("1,4,9") == (1, 4, 9)
    for bad in ("5:5", "6:3", "a:b", "", "-1:2"):
        with pytest.raises(UsageError):
            parse_seeds(bad)


def test_wilson_and_mean_intervals_match_known_values():
    # Wilson 95 % for 0/20: [0, 0.1611]; for 5/10: [0.2366, 0.7634] (standard tables).
    assert wilson_interval(0, 20) == pytest.approx((0.0, 0.16113), abs=1e-4)
    assert wilson_interval(5, 10) == pytest.approx((0.23659, 0.76341), abs=1e-4)
    mean, low, high = mean_interval([1.0, 2.0, 3.0, 4.0, 5.0])
    # t(0.975, 4) = 2.776, s = 1.5811, n = 5 -> half width 1.963.
    assert (mean, low, high) == pytest.approx((3.0, 1.037, 4.963), abs=2e-3)


def test_grid_expands_product_and_validates(tmp_path):
    exp, _ = load_experiment(None, {"set": {"field.kv": "0,0.2", "field.b_m": "1,1.5",
                                            "following.v_des_mps": "28"},
                                    "seeds": "0:2", "controllers": "focal-relative"})
    grid = exp.grid()
    assert len(grid) == 4 and all(g["following.v_des_mps"] == "28" for g in grid)
    assert {(g["field.kv"], g["field.b_m"]) for g in grid} == {
        ("0", "1"), ("0", "1.5"), ("0.2", "1"), ("0.2", "1.5")}
    assert len(list(exp.specs())) == 8
    # The store key does not depend on whether a value came as text (CLI) or a number (TOML).
    from_toml = Experiment(controllers=("focal-relative",), seeds=(0,), fixed={"field.kv": 0.2})
    from_cli = Experiment(controllers=("focal-relative",), seeds=(0,), fixed={"field.kv": "0.2"})
    assert [k for k, _ in from_toml.specs()] == [k for k, _ in from_cli.specs()]
    with pytest.raises(UsageError, match="field.kv"):
        load_experiment(None, {"set": {"field.kv": "0,-1"}})
    bad = tmp_path / "bad.toml"
    bad.write_text("envs = [\n")
    with pytest.raises(UsageError, match="malformed experiment file"):
        load_experiment(str(bad), {})
    with pytest.raises(UsageError, match="cannot read"):
        load_experiment(str(tmp_path / "missing.toml"), {})


def test_an_experiment_files_params_file_sits_under_its_set_and_the_command_line(tmp_path):
    (tmp_path / "mine.toml").write_text("[field]\nkv = 0.3\nb_m = 2.0\n")
    (tmp_path / "exp.toml").write_text('params = "mine.toml"\nseeds = "0:1"\n'
                                       '[set]\n"field.b_m" = 2.5\n')
    exp, _ = load_experiment(str(tmp_path / "exp.toml"), {})
    assert exp.fixed == {"field.kv": "0.3", "field.b_m": "2.5"}  # as parse_values gives them
    exp, _ = load_experiment(str(tmp_path / "exp.toml"), {"set": {"field.kv": "0.1"}})
    assert exp.fixed == {"field.kv": "0.1", "field.b_m": "2.5"}


def _fake_metrics(seed: int) -> EpisodeMetrics:
    return EpisodeMetrics(crashed=seed % 3 == 0, offroad=False, sim_time_s=10.0,
                          distance_m=200.0 + seed, mean_speed_mps=20.0 + seed % 5,
                          min_ttc_s=5.0, min_gap_m=3.0, rms_jerk_mps3=1.0, lane_changes=1,
                          controller_us=10.0, env_step_us=1000.0, steps=50,
                          crashed_at_fault=seed == 3, min_ttc_projected_s=2.0, ttc_ok=True,
                          max_overspeed_mps=0.0, speed_limit_ok=True, min_lon_accel_mps2=-2.0,
                          max_lon_accel_mps2=1.0, max_abs_lat_accel_mps2=1.0,
                          max_abs_yaw_rate_radps=0.1, max_abs_yaw_accel_radps2=0.1,
                          max_abs_lon_jerk_mps3=2.0, max_abs_jerk_mps3=3.0,
                          comfortable=seed % 2 == 0, arrived=seed % 3 != 0,
                          route_progress_m=200.0 + seed, crashed_head_on=False,
                          cars_passed=seed % 4, overtook=seed % 4 > 0, mean_overspeed_mps=0.0,
                          against_flow_m=0.0, limit_progress_m=300.0, pace_progress_m=250.0,
                          progress_ratio=(200.0 + seed) / 300.0, score=0.5 + 0.01 * seed,
                          score_pace=0.6 + 0.01 * seed, crashed_between_egos=False)


def test_resume_skips_done_and_retries_failed(tmp_path, monkeypatch):
    calls = []

    def fake_run(item):
        key, spec = item
        calls.append(spec.seed)
        if spec.seed == 2 and calls.count(2) == 1:
            return key, None, "RuntimeError: boom"
        return key, _fake_metrics(spec.seed), None

    monkeypatch.setattr(bench, "_run_one", fake_run)
    exp = Experiment(envs=("highway-fast-v0",), controllers=("focal-relative",),
                     seeds=(0, 1, 2, 3))
    first = bench.run_bench(exp, tmp_path, workers=1, quiet=True)
    assert first["ran"] == 4 and first["failed"] == 1
    with ResultsStore(tmp_path / "results.sqlite") as store:
        assert len(store.rows("ok")) == 3
        assert store.rows("failed")[0]["error"] == "RuntimeError: boom"
    second = bench.run_bench(exp, tmp_path, workers=1, quiet=True)
    assert second == {**second, "ran": 1, "skipped": 3, "failed": 0}
    assert calls == [0, 1, 2, 3, 2]
    with ResultsStore(tmp_path / "results.sqlite") as store:
        assert len(store.rows("ok")) == 4 and not store.rows("failed")
    with open(tmp_path / "episodes.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 4 and set(EPISODE_COLUMNS) <= set(rows[0])
    with open(tmp_path / "summary.csv") as fh:
        summary = list(csv.DictReader(fh))
    assert len(summary) == 1 and set(SUMMARY_COLUMNS) <= set(summary[0])
    assert float(summary[0]["collision_rate"]) == pytest.approx(2 / 4)  # seeds 0 and 3
    assert float(summary[0]["at_fault_rate"]) == pytest.approx(1 / 4)  # seed 3
    assert float(summary[0]["comfortable_rate"]) == pytest.approx(2 / 4)  # seeds 0 and 2
    assert (tmp_path / "collision_speed.png").stat().st_size > 1000
    # A different experiment in the same DIR is refused unless forced.
    other = Experiment(envs=("highway-fast-v0",), controllers=("circular",), seeds=(0,))
    with pytest.raises(UsageError, match="different experiment"):
        bench.run_bench(other, tmp_path, workers=1, quiet=True)


def test_wilson_interval_always_contains_the_rate():
    for n in range(1, 200):
        for k in (0, n // 3, n):
            low, high = wilson_interval(k, n)
            assert 0.0 <= low <= k / n <= high <= 1.0


def test_an_invalid_sweep_combination_is_refused_before_the_folder_is_touched(tmp_path):
    exp = Experiment(envs=("highway-fast-v0",), controllers=("focal-relative",), seeds=(0,),
                     sweep={"field.d_safe_m": [2, 6], "field.b_m": [1, 3]})
    with pytest.raises(UsageError, match="a >= b"):
        bench.run_bench(exp, tmp_path / "out", workers=1, quiet=True)
    assert not (tmp_path / "out").exists()


def test_the_same_experiment_written_differently_has_one_fingerprint():
    def exp(**kw):
        return Experiment(envs=("highway-fast-v0",), controllers=("focal-relative",), **kw)

    assert exp(fixed={"field.kv": "0.2"}).fingerprint() == exp(
        fixed={"field.kv": 0.20}).fingerprint()
    assert exp(densities=(None,)).fingerprint() == exp(densities=(1.0,)).fingerprint()
    assert exp(sweep={"field.kv": ["0.2", "0.4"]}).fingerprint() == exp(
        sweep={"field.kv": [0.4, 0.2]}).fingerprint()
    assert exp(fixed={"field.kv": 0.2}).fingerprint() != exp(fixed={"field.kv": 0.3}).fingerprint()
    assert exp(env_config={"lanes_count": "3"}).fingerprint() == exp(
        env_config={"lanes_count": 3}).fingerprint()


def test_env_config_keys_stand_in_every_row_key_and_reach_the_env():
    exp = Experiment(envs=("highway-fast-v0",), controllers=("focal-relative",), seeds=(0, 1),
                     env_config={"lanes_count": "3", "duration": "5"})
    specs = list(exp.specs())
    assert [key[3] for key, _ in specs] == ['{"env.duration":5,"env.lanes_count":3}'] * 2
    assert specs[0][1].env_config == {"lanes_count": 3, "duration": 5}
    from apf_highway.highway import make_env

    env = make_env("highway-fast-v0", env_config=specs[0][1].env_config)
    assert env.unwrapped.config["lanes_count"] == 3 and env.unwrapped.config["duration"] == 5
    with pytest.raises(UsageError, match="did you mean 'lanes_count'"):
        make_env("highway-fast-v0", env_config={"lanes_cnt": 3})


def test_a_store_from_before_a_metric_gets_its_column_and_reruns_those_episodes(tmp_path):
    import sqlite3

    key = ("focal-relative", "highway-fast-v0", 1.0, "{}", 0)
    with ResultsStore(tmp_path / "results.sqlite") as store:
        store.record(key, _fake_metrics(0))
        assert store.done_keys() == {key}
    db = sqlite3.connect(tmp_path / "results.sqlite")
    db.execute("ALTER TABLE episodes DROP COLUMN comfortable")  # as an older store had it
    db.commit()
    db.close()
    with ResultsStore(tmp_path / "results.sqlite") as store:
        assert store.done_keys() == set() and store.rows() == []  # rerun, never a default
        store.record(key, _fake_metrics(0))
        assert store.done_keys() == {key} and store.rows()[0]["comfortable"] == 1.0


def test_paired_comparisons_are_written_against_the_chosen_baseline(tmp_path, monkeypatch):
    monkeypatch.setattr(bench, "_run_one", lambda item: (item[0], _fake_metrics(item[1].seed),
                                                         None))
    exp = Experiment(envs=("highway-fast-v0",), controllers=("focal-relative", "idm-mobil"),
                     seeds=(0, 1, 2))
    bench.run_bench(exp, tmp_path / "default", workers=1, quiet=True)
    assert not (tmp_path / "default" / "compare.csv").exists()  # no centred-ellipse ran
    bench.run_bench(exp, tmp_path / "idm", workers=1, quiet=True, baseline="idm-mobil")
    with open(tmp_path / "idm" / "compare.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert {r["controller"] for r in rows} == {"focal-relative"}
    assert {r["baseline"] for r in rows} == {"idm-mobil"} and rows[0]["n"] == "3"
    assert "Paired comparisons against idm-mobil" in (tmp_path / "idm" / "summary.md").read_text()
    with pytest.raises(UsageError, match="not among the controllers"):
        bench.run_bench(exp, tmp_path / "x", workers=1, quiet=True, baseline="circular")


@pytest.mark.parametrize("path", sorted(Path(__file__).parent.parent.glob("experiments/*.toml")),
                         ids=lambda p: p.name)
def test_every_shipped_experiment_file_is_valid(path):
    """The experiment files the README and Makefile run load, name known envs and controllers,
    and build every episode (env config and parameters checked) without running one."""
    exp, _ = load_experiment(str(path), {})
    specs = list(exp.specs())
    assert specs and all(spec.env in exp.envs for _, spec in specs)


def test_a_stored_row_names_the_episode_it_ran():
    """`spec_from_row` is the inverse of the store key: overrides, env config keys, the stock
    road and (for envs with one) the density come back as the experiment built them."""
    for env, density in (("highway-v0", 2.0), ("roundabout-v0", None)):
        exp = Experiment(envs=(env,), controllers=("focal-relative",), seeds=(5,),
                         densities=(density,), fixed={"field.kv": 0.2},
                         env_config={"duration": 12}, stock_sim=True)
        for key, spec in exp.specs():
            row = dict(zip(("controller", "env", "density", "params", "seed"), key, strict=True))
            assert bench.spec_from_row(row) == spec
