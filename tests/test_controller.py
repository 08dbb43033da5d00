"""Highway controller: observation handling (fast) and closed-loop behaviour (marked episode)."""

from pathlib import Path

import numpy as np
import pytest
from experiment_scripts import load
from hypothesis import given, settings
from hypothesis import strategies as st

from apf_highway import step
from apf_highway.controller import APFController
from apf_highway.episode import EpisodeSpec, drive, run_episode
from apf_highway.fields import SHAPES
from apf_highway.highway import make_env, staged_scene
from apf_highway.params import Params, load_params_file
from apf_highway.scene import ObservationError, read_observation

EGO_S = 100.0


def test_absent_rows_are_dropped_and_a_non_finite_present_row_is_an_error():
    obs = np.array([[1, 100.0, 4.0, 25.0, 0.0, 1.0, 0.0],
                    [1, 20.0, 0.0, -3.0, 0.0, 1.0, 0.0],
                    [0, np.nan, 0.0, 0.0, 0.0, 1.0, 0.0],  # absent: anything goes
                    [0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]])
    ego_p, ego_v, obs_p, obs_v, heading = read_observation(obs)
    np.testing.assert_allclose(obs_p, [[120.0, 4.0]])
    np.testing.assert_allclose(obs_v, [[22.0, 0.0]])
    bad = obs.copy()
    bad[0, 1] = np.inf
    with pytest.raises(ObservationError, match="ego row"):
        read_observation(bad)
    bad = obs.copy()
    bad[1, 3] = np.nan
    with pytest.raises(ObservationError, match="row 1 .* vx = nan"):
        read_observation(bad)
    with pytest.raises(ObservationError, match="features"):
        read_observation(obs[:, :5])


def test_normalised_observation_is_refused_with_a_clear_error():
    import gymnasium as gym

    env = gym.make("highway-fast-v0", config={"action": {"type": "ContinuousAction"}})
    env.reset(seed=0)
    with pytest.raises(ObservationError, match="Kinematics|features|unnormalised"):
        APFController("focal-relative").reset(env)
    env.close()


def test_empty_road_gives_finite_action_and_speeds_up():
    env = make_env("highway-fast-v0", vehicles_count=0, duration_s=5)
    obs, _ = env.reset(seed=0)
    ctrl = APFController("focal-relative")
    metrics = drive(env, ctrl, obs)
    assert not metrics.crashed and not metrics.offroad
    assert ctrl.last.accel_mps2 > 0 and np.isfinite(ctrl.last.steering_rad)


def _staged(shape, cars, cut_in=None, duration=15.0, ego_lane=1, ego_speed=25.0, params=None):
    env, obs = staged_scene("highway-fast-v0", (ego_lane, EGO_S, ego_speed), cars, cut_in,
                            duration_s=duration)
    ctrl = APFController(shape, params)
    trace = []

    def on_frame(env_, _driver):
        ego = env_.unwrapped.vehicle
        trace.append((ego.lane_index[2], *ego.lane.local_coordinates(ego.position)))

    metrics = drive(env, ctrl, obs, on_frame)
    others = [v for v in env.unwrapped.road.vehicles if v is not env.unwrapped.vehicle]
    env.close()
    return metrics, np.array(trace), others


def _comfort_settings() -> Params:
    """The comfort settings (experiments/params/comfort.toml, which comfort.toml runs)."""
    path = Path(__file__).parents[1] / "experiments" / "params" / "comfort.toml"
    return Params().with_overrides(load_params_file(path))


@pytest.mark.episode
@pytest.mark.parametrize("shape", SHAPES)
def test_slow_car_ahead_with_free_lane_is_passed(shape):
    metrics, trace, others = _staged(shape, [(1, EGO_S + 40, 15.0)], duration=20)
    assert not metrics.crashed and not metrics.offroad
    assert metrics.lane_changes >= 1
    assert trace[-1, 1] > others[0].lane.local_coordinates(others[0].position)[0] + 5


@pytest.mark.episode
@pytest.mark.parametrize("shape", SHAPES)
def test_a_pass_at_speed_keeps_within_nuplans_bounds_with_the_comfort_settings(shape):
    """A 15 m/s car 60 m ahead of the 25 m/s ego, the lane beside free: with the comfort
    settings the ego passes it within every nuPlan bound; with the defaults the same pass
    accelerates at 3 m/s^2 and its lane change jerks past 8.37 m/s^3."""
    cars = [(1, EGO_S + 60, 15.0)]
    metrics, _, _ = _staged(shape, cars, duration=20, params=_comfort_settings())
    assert not metrics.crashed and not metrics.offroad and metrics.lane_changes >= 1
    assert metrics.comfortable
    stock, _, _ = _staged(shape, cars, duration=20)
    assert stock.lane_changes >= 1 and not stock.comfortable
    assert stock.max_abs_jerk_mps3 > 8.37 > metrics.max_abs_jerk_mps3


@pytest.mark.episode
@pytest.mark.parametrize("shape", SHAPES)
def test_slow_car_ahead_with_both_neighbours_blocked_is_followed(shape):
    platoons = [(lane, EGO_S + ds, 18.0) for lane in (0, 2) for ds in np.arange(-10.0, 200, 11)]
    cars = [(1, EGO_S + 40, 18.0), *platoons]  # side lanes: platoons with 6 m gaps
    metrics, trace, others = _staged(shape, cars, duration=15)
    assert not metrics.crashed and not metrics.offroad
    assert metrics.min_gap_m > 1.0
    assert set(trace[:, 0]) == {1}  # never left its lane


@pytest.mark.episode
@pytest.mark.parametrize("shape", SHAPES)
def test_cut_in_is_survived_by_braking(shape):
    """A car 7 m ahead (bumper gap), 5 m/s slower, steers into the ego's lane."""
    metrics, _, _ = _staged(shape, [(2, EGO_S + 12, 20.0)], cut_in={0: 1}, duration=10)
    assert not metrics.crashed
    assert metrics.min_gap_m > 0.0  # no contact


@pytest.mark.episode
@pytest.mark.parametrize("shape", SHAPES)
def test_crawling_car_too_close_to_stop_for_is_escaped_by_an_emergency_lane_change(shape):
    """25 m/s towards a 2 m/s car 35 m ahead (stopping needs 8 m/s^2, the limit is 5); both
    neighbour lanes have a car 12 m ahead at 25 m/s, too close for a normal change."""
    cars = [(1, EGO_S + 40, 2.0), (0, EGO_S + 17, 25.0), (2, EGO_S + 17, 25.0)]
    metrics, trace, _ = _staged(shape, cars, duration=6)
    assert not metrics.crashed and not metrics.offroad
    assert trace[-1, 0] != 1
    off = Params().with_overrides({"lanes.emergency_lane_change": False})
    assert _staged(shape, cars, duration=6, params=off)[0].crashed  # what the escape avoids
    comfy, comfy_trace, _ = _staged(shape, cars, duration=6, params=_comfort_settings())
    assert not comfy.crashed and comfy_trace[-1, 0] != 1  # the lateral-jerk cap lets it escape


@settings(max_examples=50, deadline=None)
@given(cap=st.floats(0.05, np.pi / 2), speed=st.floats(1.0, 2.0), past=st.floats(0.02, 0.3))
def test_the_heading_reference_stops_at_its_cap(cap, speed, past):
    """Asked for more lateral speed than the speed allows (4 m off the target lane at 1-2 m/s),
    the steering holds the heading at `heading_offset_max_rad` off the lane: no steering there,
    towards the cap from either side of it."""
    params = Params().with_overrides({"steering.heading_offset_max_rad": cap})
    fp, rp, cp = (group.record[0] for group in (params.field, params.road, params.controller))

    def steering(heading):
        return step.steering_command(-4.0, 0.0, 0.0, -10.0, 10.0, speed, heading, 0.0, 0.0,
                                     1 / 15, 5.0, fp, rp, cp)

    assert steering(cap) == pytest.approx(0.0, abs=1e-9)
    assert steering(cap - past) > 0 > steering(cap + past)


@pytest.mark.episode
@pytest.mark.parametrize("shape", ["focal-relative", "focal-obstacle"])
def test_a_lane_change_at_walking_pace_does_not_overshoot_the_new_lane(shape):
    """highway-v0, the ego at 4 m/s, stopped cars 7 m ahead (bumper gap) in its lane and the
    lane to its right (experiments/studies/slow_lane_change.py): it changes to the free lane on
    its left
    and ends on its centre line. With the old heading cap of pi/4 the same change swings 1.6-1.9
    m past that centre line (density 3's seeds 1045 and 1054 swung back into a stopped car). The
    circular and centred fields, wider beside a slow car, stop behind it here."""
    swing = load("slow_lane_change").swing
    changes, past = swing(shape, 4.0, 12.0, Params().steering.heading_offset_max_rad)
    assert changes == 1 and past < 0.3
    changes, past = swing(shape, 4.0, 12.0, np.pi / 4)
    assert changes >= 1 and past > 1.0


def _follow_then_leader_stops(shape, worst_case):
    """highway-v0 (15 Hz), both neighbour lanes blocked by cars alongside: the ego (25 m/s,
    wanting 30) closes on a 25 m/s leader 40 m ahead and follows it for 8 s; then the leader
    brakes at highway-env's maximum (IDMVehicle.ACC_MAX, 6 m/s^2) to a stop. Returns whether
    the ego crashed, and the leader's speed at the end [m/s]."""
    env, obs = staged_scene("highway-v0", (1, EGO_S, 25.0),
                            [(1, EGO_S + 40.0, 25.0), (0, EGO_S, 25.0), (2, EGO_S, 25.0)],
                            duration_s=16)
    leader = env.unwrapped.road.vehicles[1]
    ctrl = APFController(shape, Params().with_overrides(
        {"following.worst_case_following": worst_case, "lanes.lane_change": False}))

    def on_frame(env_, _driver):
        if env_.unwrapped.time >= 8.0:
            leader.target_speed = 0.0  # IDM's free-road term then asks -inf, clipped to -6

    metrics = drive(env, ctrl, obs, on_frame)
    env.close()
    return metrics.crashed, leader.speed


@pytest.mark.episode
@pytest.mark.parametrize("shape", SHAPES)
def test_the_following_gap_lets_the_ego_stop_when_the_leader_brakes_at_the_env_maximum(shape):
    """The worst-case following limit keeps the ego where braking at its own 5 m/s^2 stops it
    behind a leader braking at 6; without it the same scene ends in the leader's boot."""
    crashed, leader_speed = _follow_then_leader_stops(shape, worst_case=True)
    assert not crashed and leader_speed < 1.0  # the leader did stop, the ego behind it
    assert _follow_then_leader_stops(shape, worst_case=False)[0]


@pytest.mark.episode
@pytest.mark.parametrize("shape", SHAPES)
def test_car_in_next_lane_at_same_s_does_not_push_ego_out(shape):
    metrics, trace, _ = _staged(shape, [(2, EGO_S, 25.0), (0, EGO_S, 25.0)], duration=8,
                                ego_speed=25.0)
    assert not metrics.crashed and metrics.lane_changes == 0
    assert np.abs(trace[:, 2]).max() < 1.0  # lateral offset inside its own lane [m]


@pytest.mark.episode
@pytest.mark.parametrize("controller", [*SHAPES, "idm-mobil"])
def test_random_traffic_episodes(controller):
    """Seeds 2000-2002 were never used for tuning."""
    for seed in (2000, 2001, 2002):
        m = run_episode(EpisodeSpec("highway-fast-v0", controller, seed))
        assert not m.crashed and not m.offroad, seed
        assert m.mean_speed_mps > 18.0, seed


@pytest.mark.episode
def test_episode_is_deterministic():
    spec = EpisodeSpec("highway-fast-v0", "focal-relative", 2003)
    a, b = run_episode(spec).to_dict(), run_episode(spec).to_dict()
    for timing in ("controller_us", "env_step_us"):
        a.pop(timing), b.pop(timing)
    assert a == b


@pytest.mark.slow
@pytest.mark.parametrize("shape", SHAPES)
def test_long_highway_v0_episode(shape):
    m = run_episode(EpisodeSpec("highway-v0", shape, 2004))
    assert not m.crashed and not m.offroad and m.sim_time_s >= 39.9


def test_car_overlapping_the_ego_gives_a_finite_braking_action():
    env, obs = staged_scene("highway-fast-v0", (1, EGO_S, 25.0), [(1, EGO_S + 2.0, 20.0)])
    ctrl = APFController("focal-relative")
    ctrl.reset(env)
    action = ctrl.act(obs)
    assert np.all(np.isfinite(action)) and action[0] < 0  # brakes
    env.close()


def _rolling_back(rear_gap_m=None):
    """The ego stopped 3 m behind a car whose own leader, a parked car, stands 0.5 m ahead of
    it: that car's IDM brakes at a standstill and rolls back at the ego, as cars do in
    highway-env's jams. Optionally a parked car `rear_gap_m` behind the ego. Returns the episode's
    metrics, the ego's lowest speed [m/s], how far back the rolling car came (its lowest s [m])
    and whether the car behind was hit."""
    from highway_env.vehicle.kinematics import Vehicle

    env, obs = staged_scene("highway-fast-v0", (1, EGO_S, 0.0), [(1, EGO_S + 8.0, 0.0)],
                            duration_s=8)
    road = env.unwrapped.road
    roller = road.vehicles[1]
    roller.target_speed = 2.0
    lane = roller.lane
    parked = [EGO_S + 13.5] + ([EGO_S - 5.0 - rear_gap_m] if rear_gap_m is not None else [])
    for s in parked:
        road.vehicles.append(Vehicle(road, lane.position(s, 0.0), lane.heading_at(s), 0.0))
    obs = env.unwrapped.observation_type.observe()
    seen = []

    def on_frame(env_, _driver):
        seen.append((env_.unwrapped.vehicle.speed, lane.local_coordinates(roller.position)[0]))

    params = Params().with_overrides({"lanes.lane_change": False,
                                      "lanes.emergency_lane_change": False})
    metrics = drive(env, APFController("focal-relative", params), obs, on_frame)
    rear_hit = rear_gap_m is not None and road.vehicles[-1].crashed
    env.close()
    speeds, roller_s = zip(*seen, strict=True)
    return metrics, min(speeds), min(roller_s), rear_hit


@pytest.mark.episode
def test_the_ego_backs_off_a_car_rolling_back_at_it():
    metrics, lowest, roller_s, _ = _rolling_back()
    assert roller_s - 5.0 < EGO_S + 2.5  # it came back past where the ego's front stood
    assert not metrics.crashed and lowest < -0.5


@pytest.mark.episode
def test_backing_off_stops_short_of_a_car_behind():
    metrics, lowest, _, rear_hit = _rolling_back(rear_gap_m=3.0)
    assert not rear_hit and not metrics.crashed_at_fault
    assert lowest < 0.0  # it used the room it had


def test_braking_stops_at_a_standstill_and_never_reverses():
    """Behind a stopped car, 0.5 m/s: the brake brings the ego exactly to rest in one policy step
    (not to -0.5 m/s); a rolling-back ego accelerates forward to rest."""
    import dataclasses

    from apf_highway.scene import build_scene

    env, obs = staged_scene("highway-fast-v0", (1, EGO_S, 0.5), [(1, EGO_S + 6.5, 0.0)])
    ctrl = APFController("focal-relative")
    ctrl.reset(env)
    scene = build_scene(obs, ctrl.tracker)
    assert ctrl.decide(scene).accel_mps2 == pytest.approx(-0.5 / ctrl.dt)
    rolling_back = dataclasses.replace(scene, ego_v=np.array([-0.4, 0.0]))
    assert ctrl.decide(rolling_back).accel_mps2 == pytest.approx(0.4 / ctrl.dt)
    env.close()


@pytest.mark.episode
def test_compiled_straight_step_matches_the_python_scene_path():
    """The same episode driven two ways gives the same actions bit for bit: the compiled
    straight-road step, and the scene built in Python followed by `decide` (the curved-road
    path)."""

    def actions(python_scene):
        env = make_env("highway-fast-v0", duration_s=8)
        obs, _ = env.reset(seed=2011)
        ctrl = APFController("focal-relative")
        ctrl.reset(env)
        out, done = [], False
        while not done:
            if python_scene:
                ctrl.tracker.road_now = None  # as on a curved road: build_scene, then decide
            action = ctrl.act(obs)
            out.append(action)
            obs, _, terminated, truncated, _ = env.step(action)
            done = terminated or truncated
        env.close()
        return np.array(out)

    np.testing.assert_array_equal(actions(False), actions(True))


def test_controller_pickles_after_a_step_and_the_copy_drives_on_identically():
    import pickle

    env = make_env("highway-fast-v0", duration_s=3)
    obs, _ = env.reset(seed=2012)
    ctrl = APFController("centred-ellipse")
    ctrl.reset(env)
    obs, *_ = env.step(ctrl.act(obs))
    copy = pickle.loads(pickle.dumps(ctrl))
    np.testing.assert_array_equal(copy.act(obs), ctrl.act(obs))
    env.close()


def test_a_non_finite_command_is_refused_with_an_error_naming_the_cause(monkeypatch):
    """Bounds keep the parameters' maths finite; should a command still come out non-finite,
    the controller refuses to send it (the CLI exits 2) instead of handing NaN to the env."""
    from apf_highway import step
    from apf_highway.controller import NonFiniteActionError
    from apf_highway.errors import UsageError

    env, obs = staged_scene("highway-fast-v0", (1, EGO_S, 25.0), [(1, EGO_S + 20.0, 20.0)])
    ctrl = APFController("focal-relative")
    ctrl.reset(env)
    nan_step = step.StepResult(1, float("nan"), 0.0, 1)
    monkeypatch.setattr(step, "straight_step", lambda *args: nan_step)
    monkeypatch.setattr(step, "control_step", lambda *args: nan_step)
    with pytest.raises(NonFiniteActionError, match="non-finite command") as info:
        ctrl.act(obs)
    assert isinstance(info.value, UsageError)
    env.close()


def test_a_default_highway_env_without_the_controller_config_is_refused_naming_the_helper():
    import gymnasium as gym

    env = gym.make("highway-v0")
    env.reset(seed=0)
    with pytest.raises(ObservationError, match="controller_config"):
        APFController("focal-relative").reset(env)
    env.close()


def test_too_few_observed_vehicles_are_refused():
    import gymnasium as gym

    from apf_highway.highway import controller_config

    config = controller_config()
    config["observation"]["vehicles_count"] = 2
    env = gym.make("highway-fast-v0", config=config)
    env.reset(seed=0)
    with pytest.raises(ObservationError, match="at least 7 observed vehicles"):
        APFController("focal-relative").reset(env)
    env.close()
