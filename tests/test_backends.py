"""Determinism across processes and backends: same rows except the timing columns."""

import pytest

from apf_highway.bench import Experiment, run_bench
from apf_highway.store import ResultsStore

TIMING = ("controller_us", "env_step_us")
EXP = Experiment(envs=("highway-fast-v0",), controllers=("focal-relative", "idm-mobil"),
                 seeds=(2040,))


def _rows(out):
    with ResultsStore(out / "results.sqlite") as store:
        return [{k: v for k, v in r.items() if k not in TIMING} for r in store.rows()]


@pytest.mark.episode
def test_process_pool_gives_the_same_rows_as_one_process(tmp_path):
    run_bench(EXP, tmp_path / "one", workers=1, quiet=True)
    run_bench(EXP, tmp_path / "two", workers=2, quiet=True)
    one, two = _rows(tmp_path / "one"), _rows(tmp_path / "two")
    assert len(one) == 2 and one == two


@pytest.mark.episode
def test_ray_backend_gives_the_same_rows(tmp_path):
    ray = pytest.importorskip("ray")
    run_bench(EXP, tmp_path / "local", workers=1, quiet=True)
    try:
        result = run_bench(EXP, tmp_path / "ray", workers=2, backend="ray", quiet=True)
    finally:
        ray.shutdown()
    assert result["ran"] == 2 and result["failed"] == 0
    assert _rows(tmp_path / "local") == _rows(tmp_path / "ray")
