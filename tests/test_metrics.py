"""Closed-loop metrics against hand-computed trajectories and staged collisions."""

import numpy as np
import pytest
from highway_env.vehicle.kinematics import Vehicle

from apf_highway import comfort, safety
from apf_highway.compare import paired_comparisons, select_rows
from apf_highway.episode import drive
from apf_highway.highway import staged_scene
from apf_highway.stats import mcnemar_exact_p, mean_interval, signed_rank_p

DT = 1 / 15


def straight(accel_of_t, seconds=6.0, v0=20.0):
    """A car driving along x with acceleration accel_of_t(t) [m/s^2]: (velocity, heading)."""
    t = np.arange(0.0, seconds, DT)
    a = accel_of_t(t)
    v = v0 + np.concatenate([[0.0], np.cumsum((a[1:] + a[:-1]) / 2 * DT)])
    return np.column_stack([v, np.zeros_like(v)]), np.zeros_like(v), t


@pytest.mark.parametrize("a, comfortable", [(1.0, True), (-3.0, True), (3.0, False),
                                            (-5.0, False)])
def test_constant_acceleration(a, comfortable):
    velocity, heading, _ = straight(lambda t: np.full_like(t, a))
    c = comfort.comfort(velocity, heading, DT)
    assert c.min_lon_accel_mps2 == pytest.approx(a, abs=1e-6)
    assert c.max_lon_accel_mps2 == pytest.approx(a, abs=1e-6)
    assert c.max_abs_lon_jerk_mps3 < 1e-6 and c.max_abs_lat_accel_mps2 < 1e-6
    assert c.max_abs_yaw_rate_radps == 0.0
    assert c.comfortable is comfortable


@pytest.mark.parametrize("omega, comfortable", [(0.2, True), (0.3, False)])
def test_circle_at_a_known_yaw_rate(omega, comfortable):
    """20 m/s on a circle: yaw rate omega, lateral acceleration v omega (4 and 6 m/s^2, the
    bound is 4.89), no longitudinal one. (The 1 s filter window smooths faster turns: at
    1 rad/s it reads 7 % high.)"""
    t = np.arange(0.0, 6.0, DT)
    heading = omega * t
    velocity = 20.0 * np.column_stack([np.cos(heading), np.sin(heading)])
    c = comfort.comfort(velocity, heading, DT)
    assert c.max_abs_yaw_rate_radps == pytest.approx(omega, rel=1e-3)
    assert c.max_abs_lat_accel_mps2 == pytest.approx(20.0 * omega, rel=2e-2)
    assert abs(c.min_lon_accel_mps2) < 0.1 * 20 * omega and c.max_abs_yaw_accel_radps2 < 1e-3
    assert c.comfortable is comfortable


def test_a_jerk_step_is_read_as_that_jerk():
    """Acceleration 0, then rising at 2 m/s^3 from t = 3 s: the longitudinal jerk reads 2 once
    the filter's window has passed the kink, and the comfort check sees it."""
    velocity, heading, t = straight(lambda t: np.where(t < 3.0, 0.0, 2.0 * (t - 3.0)))
    lon = comfort.derivative(velocity[:, 0], DT)
    jerk = comfort.derivative(lon, DT)
    late = t > 4.0
    np.testing.assert_allclose(jerk[late], 2.0, atol=0.05)
    np.testing.assert_allclose(jerk[t < 2.0], 0.0, atol=1e-6)
    assert comfort.comfort(velocity, heading, DT).max_abs_lon_jerk_mps3 == pytest.approx(
        2.0, abs=0.1)


def test_projected_time_to_collision_by_hand():
    ego = dict(ego_p=[0.0, 0.0], ego_h=0.0, ego_v=[20.0, 0.0], length=5.0, width=2.0)
    # 25 m ahead (20 m bumper gap) at 10 m/s: 20 m / 10 m/s = 2 s.
    assert safety.projected_ttc(**ego, others_p=[[25.0, 0.0]], others_h=[0.0],
                                others_v=[[10.0, 0.0]]) == pytest.approx(2.0)
    # The next lane over (4 m across): never.
    assert safety.projected_ttc(**ego, others_p=[[25.0, 4.0]], others_h=[0.0],
                                others_v=[[10.0, 0.0]]) == np.inf
    # Behind the ego, or the ego stopped: not the ego's TTC.
    assert safety.projected_ttc(**ego, others_p=[[-10.0, 0.0]], others_h=[0.0],
                                others_v=[[30.0, 0.0]]) == np.inf
    stopped = {**ego, "ego_v": [0.0, 0.0]}
    assert safety.projected_ttc(**stopped, others_p=[[8.0, 0.0]], others_h=[0.0],
                                others_v=[[0.0, 0.0]]) == np.inf


@pytest.mark.parametrize("other_p, other_v, ego_v, fault", [
    ([-5.0, 0.0], [30.0, 0.0], [20.0, 0.0], False),  # rear-ended by a faster car
    ([5.0, 0.0], [10.0, 0.0], [20.0, 0.0], True),  # the ego drove into a slower car
    ([1.0, 2.5], [20.0, -2.0], [20.0, 0.0], False),  # a cut-in hits the ego's side
    ([1.0, 2.5], [20.0, 0.0], [20.0, 1.5], True),  # the ego swerved into a car beside it
    ([5.0, 0.0], [0.0, 0.0], [0.2, 0.0], False),  # the ego was stopped
    ([5.0, 0.0], [-1.5, 0.0], [-0.8, 0.0], False),  # backing off, a car rolled back into it
    ([-5.0, 0.0], [0.0, 0.0], [-1.0, 0.0], True),  # the ego reversed into a stopped car
])
def test_at_fault_rule(other_p, other_v, ego_v, fault):
    assert safety.at_fault([0.0, 0.0], 0.0, ego_v, other_p, other_v, 0.0, 5.0, 2.0) is fault


class ConstantDriver:
    """Sends one fixed action: a driver that does not avoid anything."""

    def __init__(self, action):
        self.action = np.array(action, dtype=np.float32)

    def reset(self, env):
        pass

    def act(self, obs):
        return self.action


def _staged_crash(ego_speed, car, action=(0.0, 0.0)):
    env, obs = staged_scene("highway-fast-v0", (1, 100.0, ego_speed), [], duration_s=6)
    road = env.unwrapped.road
    lane = road.network.get_lane(("0", "1", car["lane"]))
    vehicle = Vehicle(road, lane.position(car["s"], car.get("d", 0.0)),
                      lane.heading_at(car["s"]) + car.get("heading", 0.0), car["speed"])
    road.vehicles.append(vehicle)
    metrics = drive(env, ConstantDriver(action), obs)
    env.close()
    return metrics


@pytest.mark.episode
def test_staged_collisions_are_classified():
    rear_ended = _staged_crash(10.0, {"lane": 1, "s": 80.0, "speed": 25.0})
    assert rear_ended.crashed and not rear_ended.crashed_at_fault
    into_slower = _staged_crash(25.0, {"lane": 1, "s": 130.0, "speed": 5.0})
    assert into_slower.crashed and into_slower.crashed_at_fault
    cut_in = _staged_crash(20.0, {"lane": 2, "s": 104.0, "speed": 20.0, "heading": -0.35})
    assert cut_in.crashed and not cut_in.crashed_at_fault


def test_intervals_and_tests_match_scipy_by_hand():
    from scipy import stats

    diffs = [0.5, 1.0, -0.2, 0.8, 1.1, 0.3]
    mean, low, high = mean_interval(diffs)
    half = stats.t.ppf(0.975, 5) * np.std(diffs, ddof=1) / np.sqrt(6)
    assert (mean, low, high) == pytest.approx((np.mean(diffs), np.mean(diffs) - half,
                                               np.mean(diffs) + half))
    assert signed_rank_p(diffs) == pytest.approx(stats.wilcoxon(diffs).pvalue)
    assert signed_rank_p([0.0, 0.0]) == 1.0
    assert mcnemar_exact_p(0, 6) == pytest.approx(2 * 0.5**6)  # 6 discordant, all one way
    assert mcnemar_exact_p(0, 0) == 1.0


def test_paired_comparisons_pair_by_seed_and_count_discordant_pairs():
    def row(controller, seed, speed, crashed):
        return {"controller": controller, "env": "highway-v0", "density": 1.0, "params": "{}",
                "seed": seed, "mean_speed_mps": speed, "crashed": crashed}

    rows = [row("centred-ellipse", s, 20.0 + s, s == 3) for s in range(6)]
    rows += [row("focal-relative", s, 21.0 + s, s in (4, 5)) for s in range(6)]
    rows.append(row("focal-relative", 99, 0.0, True))  # no baseline episode: not paired
    out = {r["metric"]: r for r in paired_comparisons(rows, "centred-ellipse")}
    assert set(out) == {"mean_speed_mps", "crashed"}  # metrics the rows lack are skipped
    speed = out["mean_speed_mps"]
    assert speed["n"] == 6 and speed["mean_diff"] == pytest.approx(1.0)
    assert speed["ci_low"] == speed["ci_high"] == pytest.approx(1.0)  # every difference is 1
    crashed = out["crashed"]
    assert (crashed["only_controller"], crashed["only_baseline"]) == (2, 1)
    assert crashed["p_value"] == pytest.approx(1.0)
    assert paired_comparisons(rows, "idm-mobil") == []  # no baseline in the rows


def test_select_rows_keeps_the_asked_rows_of_the_asked_controllers_in_order(tmp_path):
    path = tmp_path / "episodes.csv"
    lines = ["controller,env,density,params,seed,crashed"]
    lines += [f"{c},highway-v0,{d},{{}},{s},{int(s % 2 == 0)}"
              for c in ("b", "a") for d in (2.0, 1.0) for s in (11, 3, 2)]
    path.write_text("\n".join(lines) + "\n")
    rows = select_rows(path, lambda r: r["crashed"] == "1", "a")
    assert [(r["controller"], r["density"], r["seed"]) for r in rows] == [
        ("a", "1.0", "2"), ("a", "2.0", "2")]
    assert len(select_rows(path, lambda r: True)) == 12
    assert [r["seed"] for r in select_rows(path, lambda r: True, "b")[:3]] == ["2", "3", "11"]


def test_a_car_between_two_lanes_that_do_not_quite_meet_is_on_the_road():
    """racetrack-v0's f-g lanes, 5 m wide, lie 5.09 m apart: a car at the seam is on neither
    lane (highway-env's own flag is False); it is on the road, between two lanes of one road,
    and a car beyond the outer lane's edge is not."""
    import gymnasium as gym

    from apf_highway.metrics import on_road

    env = gym.make("racetrack-v0")
    env.reset(seed=0)
    road = env.unwrapped.road
    inner, outer = road.network.get_lane(("f", "g", 0)), road.network.get_lane(("f", "g", 1))
    s = inner.length / 2
    seam = (inner.position(s, 0.0) + outer.position(s, 0.0)) / 2
    assert not inner.on_lane(seam) and not outer.on_lane(seam)  # the seam the test is about
    at_seam = Vehicle(road, seam, inner.heading_at(s), 10.0)
    assert not at_seam.on_road and on_road(road.network, at_seam)
    beyond = Vehicle(road, outer.position(s, outer.width), outer.heading_at(s), 10.0)
    assert not on_road(road.network, beyond)
    env.close()
