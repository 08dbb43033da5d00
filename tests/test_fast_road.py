"""The fast road answers as highway-env's own road does, tie-breaking included."""

import numpy as np
import pytest
from highway_env.road.regulation import RegulatedRoad
from highway_env.road.road import Road, RoadNetwork
from highway_env.vehicle.kinematics import Vehicle

from apf_highway.bench import Experiment
from apf_highway.fast_observation import FastKinematicObservation
from apf_highway.fast_road import FastRegulatedRoad, FastRoad
from apf_highway.highway import make_env


def _check_module():
    from experiment_scripts import load

    return load("check_fast_road")


def test_neighbours_match_highway_env_with_ties_and_cars_off_the_lane():
    network = RoadNetwork.straight_road_network(lanes=3, length=1000)
    rng = np.random.default_rng(7)
    stock = Road(network=network)
    lane_of = [int(k) for k in rng.integers(0, 3, 40)]
    s_of = [float(s) for s in rng.choice([100.0, 120.0, 150.0, 150.0, 180.0], 40)]  # ties
    for lane_id, s in zip(lane_of, s_of, strict=True):
        lane = network.get_lane(("0", "1", lane_id))
        stock.vehicles.append(Vehicle(stock, lane.position(s, rng.uniform(-2.4, 2.4)), 0.0, 20.0))
    fast = FastRoad(network=network, vehicles=stock.vehicles)
    fast._lanes_now = {}  # as during an act phase
    for vehicle in stock.vehicles:
        for lane_id in range(3):
            index = ("0", "1", lane_id)
            assert fast.neighbour_vehicles(vehicle, index) == stock.neighbour_vehicles(
                vehicle, index)
    fast._lanes_now = None  # outside it: highway-env's own method
    assert fast.neighbour_vehicles(stock.vehicles[0]) == stock.neighbour_vehicles(
        stock.vehicles[0])


def test_make_env_uses_the_fast_road_unless_asked_for_the_stock_one():
    env = make_env("highway-fast-v0")
    env.reset(seed=0)
    assert type(env.unwrapped.road) is FastRoad
    env = make_env("highway-fast-v0", stock_sim=True)
    env.reset(seed=0)
    assert type(env.unwrapped.road) is Road
    env = make_env("intersection-v0")  # a RegulatedRoad keeps its road rules on the fast road
    env.reset(seed=0)
    assert type(env.unwrapped.road) is FastRegulatedRoad
    assert isinstance(env.unwrapped.road, RegulatedRoad)
    keys = [k for k, _ in Experiment(seeds=(0,), controllers=("idm-mobil",),
                                     stock_sim=True).specs()]
    assert keys[0][3] == '{"sim.stock":true}'  # recorded in the row


@pytest.mark.episode
@pytest.mark.parametrize("env_id, seed", [("highway-fast-v0", 2020), ("merge-v0", 2021),
                                          ("roundabout-v0", 2022), ("intersection-v0", 2023)])
def test_every_vehicle_state_and_observation_is_identical_to_the_stock_sim(env_id, seed):
    compared, differing, observed, obs_differing, same_metrics = _check_module().compare(
        env_id, seed, "focal-relative", duration_s=10)
    assert compared > 100 and differing == 0 and same_metrics
    assert observed > 10 and obs_differing == 0


@pytest.mark.parametrize("env_id", ["highway-v0", "merge-v0", "roundabout-v0"])
def test_fast_observation_equals_highway_envs_own_byte_for_byte(env_id):
    from highway_env.envs.common.observation import KinematicObservation

    env = make_env(env_id)
    obs, _ = env.reset(seed=2030)
    core = env.unwrapped
    assert type(core.observation_type) is FastKinematicObservation
    for _ in range(5):
        obs, *_ = env.step(np.array([0.5, 0.05]))
        own = KinematicObservation.observe(core.observation_type)
        assert obs.dtype == own.dtype and obs.tobytes() == own.tobytes()
    # a config the fast path does not answer goes to highway-env's own observe
    core.observation_type.normalize = True
    assert core.observation_type.observe().tobytes() == KinematicObservation.observe(
        core.observation_type).tobytes()


def test_measure_bench_times_the_files_make_bench_runs_and_refuses_a_bad_fraction(capsys):
    from experiment_scripts import load

    script = load("measure_bench")
    files = script.bench_files()
    assert [f.name for f in files][:2] == ["highway.toml", "kv_sweep.toml"] and len(files) >= 6
    assert all(f.is_file() for f in files)
    assert script.main(["--fraction", "0"]) == 2
    assert "--fraction 0.0 must be in (0, 1]" in capsys.readouterr().err
