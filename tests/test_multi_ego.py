"""Several egos at once (intersection-multi-agent-*): one driver per controlled car, one row per
ego, collisions between egos counted apart, and stores from before egos read as single-ego."""

import sqlite3

import numpy as np
from test_bench import _fake_metrics

from apf_highway import multi_ego, route
from apf_highway.episode import EpisodeSpec, drive, run_episode
from apf_highway.highway import controller_config, make_env
from apf_highway.store import METRIC_COLUMNS, ResultsStore

ENV = "intersection-multi-agent-v1"


class StandStill:
    """A driver that asks for nothing (0 acceleration, 0 steering)."""

    name = "stand-still"

    def env_config(self, env_id):
        return controller_config(env_id=env_id)

    def reset(self, env):
        self.vehicle = env.unwrapped.vehicle

    def act(self, obs):
        return np.zeros(2, dtype=np.float32)


def test_each_controlled_car_gets_its_own_driver_route_and_row():
    rows = run_episode(EpisodeSpec(ENV, "focal-relative", 0, env_config={"duration": 3}))
    assert len(rows) == 2 and all(not m.crashed_between_egos for m in rows)
    driver = multi_ego.MultiEgo(StandStill)
    env = make_env(ENV, driver_config=driver.env_config(ENV))
    env.reset(seed=0)
    driver.reset(env)
    core = env.unwrapped
    assert [d.vehicle for d in driver.drivers] == core.controlled_vehicles
    assert driver.views[1].vehicle is core.controlled_vehicles[1]
    assert driver.views[1].road is core.road  # the view is live: the env's own attributes
    ends = [route.plan(v).lanes[-1] for v in driver.views]
    assert ends == [("il1", "o1", 0), ("il0", "o0", 0)]  # each to its first exit road


def test_a_collision_between_two_egos_is_counted_apart():
    driver = multi_ego.MultiEgo(StandStill)
    env = make_env(ENV, driver_config=driver.env_config(ENV), env_config={"duration": 3})
    obs, _ = env.reset(seed=0)
    first, second = env.unwrapped.controlled_vehicles
    second.position = first.position + 3.0 * np.array([np.cos(first.heading),
                                                        np.sin(first.heading)])
    second.heading = first.heading + np.pi  # head to head, 3 m apart
    rows = drive(env, driver, obs)
    assert all(m.crashed and m.crashed_between_egos for m in rows)


def test_a_store_from_before_egos_is_rebuilt_with_ego_0(tmp_path):
    path = tmp_path / "results.sqlite"
    old = [c for c in METRIC_COLUMNS if c != "crashed_between_egos"]
    db = sqlite3.connect(path)
    db.executescript(
        "CREATE TABLE episodes (controller TEXT NOT NULL, env TEXT NOT NULL, density REAL NOT "
        "NULL, params TEXT NOT NULL, seed INTEGER NOT NULL, status TEXT NOT NULL, error TEXT, "
        + "".join(f"{c} REAL, " for c in old)
        + "PRIMARY KEY (controller, env, density, params, seed));"
        "CREATE TABLE meta (key TEXT PRIMARY KEY, value TEXT NOT NULL);"
        "INSERT INTO meta VALUES ('tool', 'apf-highway');")
    values = _fake_metrics(4).to_dict()
    db.execute(f"INSERT INTO episodes VALUES ('focal-relative', 'highway-v0', 1.0, '{{}}', 4, "
               f"'ok', NULL, {', '.join('?' * len(old))})", [float(values[c]) for c in old])
    db.commit()
    db.close()
    with ResultsStore(path) as store:
        assert store.done_keys() == {("focal-relative", "highway-v0", 1.0, "{}", 4)}
        (row,) = store.rows()
        assert row["ego"] == 0 and row["crashed_between_egos"] == 0.0
        store.record(("focal-relative", ENV, 0.0, "{}", 4), [_fake_metrics(1), _fake_metrics(2)])
        assert [r["ego"] for r in store.rows() if r["env"] == ENV] == [0, 1]
        store.record(("focal-relative", ENV, 0.0, "{}", 4), [_fake_metrics(1), _fake_metrics(2)])
        assert len(store.rows()) == 3  # recorded again: replaced, not added
