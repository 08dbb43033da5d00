"""Routes through the network and the crossing-traffic field: path tables, path coordinates, the
field's gap vector for cars that meet at an angle, and intersection-v0's spawn rate."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from apf_highway import route, step
from apf_highway.fields import SHAPE_CODES
from apf_highway.highway import make_env
from apf_highway.params import Params

FP = Params().field.record[0]


@pytest.fixture(scope="module", params=["roundabout-v0", "intersection-v0"])
def planned(request):
    env = make_env(request.param)
    env.reset(seed=0)
    return request.param, env.unwrapped, route.plan(env.unwrapped)


def test_routes_go_to_the_envs_own_destination(planned):
    env_id, core, rt = planned
    goal = {"roundabout-v0": "nxs", "intersection-v0": "o1"}[env_id]
    assert rt.lanes[0] == core.road.network.get_closest_lane_index(core.vehicle.position,
                                                                   core.vehicle.heading)
    assert rt.lanes[-1][1] == goal
    assert all(a[1] == b[0] for a, b in zip(rt.lanes, rt.lanes[1:], strict=False))
    assert 0 < rt.exit_s_m < rt.end_s_m < rt.table[-1, step.PATH_S]


def test_path_is_continuous_across_lane_ends(planned):
    """Samples about PATH_STEP_M apart, heading turning smoothly, even where roundabout-v0's
    entry and exit lanes begin metres off the ring's lane ends (the bridges)."""
    _, _, rt = planned
    table = rt.table
    gaps = np.hypot(*np.diff(table[:, :2], axis=0).T)
    assert gaps.max() < 1.5 * route.PATH_STEP_M and gaps.min() > 0.5 * route.PATH_STEP_M
    turn = np.abs(np.angle(np.exp(1j * np.diff(table[:, step.PATH_HEADING]))))
    assert turn.max() < 0.2
    assert np.all(np.diff(table[:, step.PATH_S]) > 0)
    assert table[:, step.PATH_CURVATURE].max() < 0.3


def test_no_route_without_a_destination():
    env = make_env("highway-v0", vehicles_count=0)
    env.reset(seed=0)
    assert route.destination(env.unwrapped) is None and route.plan(env.unwrapped) is None


def test_path_coords_of_samples_and_offsets(planned):
    _, _, rt = planned
    table = rt.table
    for j in range(0, len(table) - 1, 37):
        x, y, h, s = table[j, :4]
        for d in (-1.5, 0.0, 1.5):  # highway-env's lateral: (-sin h, cos h)
            k, s_got, d_got = step.path_coords(x - d * math.sin(h), y + d * math.cos(h), table,
                                               -1)
            assert k == j and s_got == pytest.approx(s, abs=1e-9)
            assert d_got == pytest.approx(d, abs=1e-9)
        # the windowed search (the ego's) finds the same sample
        assert step.path_coords(x, y, table, max(j - 5, 0))[0] == j


def test_footprint_extents_of_parallel_and_crossing_cars():
    assert step.footprint_extents(0.0, FP) == pytest.approx((5.0, 2.0))
    assert step.footprint_extents(math.pi, FP) == pytest.approx((5.0, 2.0))
    assert step.footprint_extents(math.pi / 2, FP) == pytest.approx((3.5, 3.5))


@settings(max_examples=300, deadline=None)
@given(shape=st.sampled_from(range(4)), rs=st.floats(-60, 60), rd=st.floats(-8, 8),
       v_obs=st.floats(0, 35), v_ego=st.floats(0, 35))
def test_crossing_eta_is_the_lane_field_for_parallel_cars(shape, rs, rd, v_obs, v_ego):
    """A car parallel to the ego whose field's axis lies along the lane: the axis-frame gap
    vector of `crossing_eta` is `one_eta`'s lane-frame one, so the value is the same."""
    geo = step.one_geometry(shape, v_obs, 0.0, v_ego, 0.0, FP)
    buffer_s = FP["buffer_s_m"] + FP["buffer_headway_s"] * v_ego
    want = step.one_eta(rs, rd, geo, buffer_s, FP)[0]
    assert step.crossing_eta(rs, rd, 0.0, geo, buffer_s, FP) == pytest.approx(want, rel=1e-9,
                                                                              abs=1e-12)


def test_crossing_car_on_a_collision_course_is_inside_the_relative_field():
    """A car crossing the ego's heading at 10 m/s whose relative path runs through the ego (ego
    at 8 m/s along s): inside the focal-relative field 15 m away, though the centre offset is
    51 degrees off the ego's heading; the same car with no relative motion is outside."""
    geo = step.one_geometry(step.FOCAL_RELATIVE, 0.0, -10.0, 8.0, 0.0, FP)  # v_rel = (-8, -10)
    r = 15.0 * np.array([-8.0, -10.0]) / math.hypot(8.0, 10.0)  # ego - car, along v_rel
    assert step.crossing_eta(r[0], r[1], -math.pi / 2, geo, 4.0, FP) < 0.5
    still = step.one_geometry(step.FOCAL_RELATIVE, 8.0, 0.0, 8.0, 0.0, FP)
    assert step.crossing_eta(r[0], r[1], 0.0, still, 4.0, FP) > 1.0


def test_intersection_spawns_at_its_own_rate():
    """intersection-v0 tries one spawn per step; at 15 Hz that would be 15 times its own 1 Hz.
    Over 10 simulated seconds at 15 Hz the env spawns about as many cars as at its own rate."""
    counts = []
    for hz in (15, 1):
        env = make_env("intersection-v0", policy_frequency=hz,
                       env_config={"duration": 10, "spawn_probability": 1.0})
        env.reset(seed=3)
        core = env.unwrapped
        seen = {id(v) for v in core.road.vehicles}
        for _ in range(10 * hz):
            env.step(np.zeros(env.action_space.shape, dtype=np.float32))
            seen |= {id(v) for v in core.road.vehicles}
        counts.append(len(seen))
    assert abs(counts[0] - counts[1]) <= 3


@settings(max_examples=400, deadline=None)
@given(shape=st.sampled_from(range(4)), angle=st.floats(-math.pi, math.pi),
       heading=st.floats(-math.pi, math.pi), vx=st.floats(-30, 30), vy=st.floats(-30, 30),
       v_ego=st.floats(0, 30), beyond=st.floats(0.0, 50.0))
def test_no_field_reaches_past_field_reach(shape, angle, heading, vx, vy, v_ego, beyond):
    """The route step skips path samples farther from a car than `field_reach`: there the field
    is 1 or more whatever the direction, the car's heading and the relative velocity."""
    buffer_s = FP["buffer_s_m"] + FP["buffer_headway_s"] * v_ego
    reach = step.field_reach(shape, math.hypot(vx, vy) + v_ego, buffer_s, FP)
    distance = reach + beyond + 1e-6
    geo = step.one_geometry(shape, vx, vy, v_ego, 0.0, FP)
    eta = step.crossing_eta(distance * math.cos(angle), distance * math.sin(angle), heading, geo,
                            buffer_s, FP)
    assert eta >= 1.0


def straight_path(length_m=60.0, step_m=1.0):
    """A path table along +x from the origin, 4 m wide, no speed limit, straight."""
    n = int(length_m / step_m) + 1
    table = np.zeros((n, step.PATH_COLUMNS))
    table[:, step.PATH_X] = table[:, step.PATH_S] = np.arange(n) * step_m
    table[:, step.PATH_WIDTH] = 4.0
    table[:, step.PATH_SPEED_LIMIT] = np.inf
    return table


def plan_records(lookahead_s):
    params = Params().with_overrides({"controller.conflict_lookahead_s": lookahead_s})
    return params.road.record[0], params.controller.record[0]


def test_arrival_plan_without_lookahead_is_the_ego_as_it_is():
    rp, cp = plan_records(0.0)
    t_at, v_at = step.arrival_plan(straight_path(), 0, 40, 0.0, 3.5, 10.0, 1 / 15, rp, cp)
    assert (t_at == 0.0).all() and (v_at == 3.5).all()


def test_arrival_plan_follows_the_speed_loop_and_stops_at_the_lookahead():
    """From a standstill the plan accelerates at a_max = 3 m/s^2 while k_speed (v_top - v) is
    larger (below 5 m/s for v_top = 10 m/s): a sample 4 m ahead is reached after
    sqrt(2 x 4 / 3) = 1.63 s, at 3 m/s^2 x 1.63 s = 4.9 m/s; the times never pass the
    lookahead, the speeds never v_top."""
    rp, cp = plan_records(3.0)
    table = straight_path()
    t_at, v_at = step.arrival_plan(table, 0, 40, 0.0, 0.0, 10.0, 1 / 150, rp, cp)
    assert t_at[4] == pytest.approx(math.sqrt(2 * 4.0 / 3.0), abs=0.01)  # still at a_max
    assert v_at[4] == pytest.approx(3.0 * t_at[4], abs=0.05)
    assert (np.diff(t_at[1:41]) >= 0).all() and t_at.max() == pytest.approx(3.0)
    assert (v_at[1:41] <= 10.0).all() and (np.diff(v_at[1:41]) >= 0).all()


def test_a_crossing_car_is_clear_by_then_only_once_it_has_passed():
    """A car crossing the path at x = 20 m from y = -15 m at 8 m/s reaches it at t = 1.9 s: an ego
    that gets there at 6 s finds it gone (33 m past: beyond even the centred ellipse, whose
    20 m reach behind a car is as long as ahead of it); one that gets there at 2 s does not."""
    table, heading = straight_path(), math.pi / 2
    for shape in SHAPE_CODES.values():
        assert step.clear_by_then(20.0, -15.0, 0.0, 8.0, heading, table, 20, 6.0, 8.0, shape, FP)
        assert not step.clear_by_then(20.0, -15.0, 0.0, 8.0, heading, table, 20, 2.0, 8.0,
                                      shape, FP)


def test_a_car_that_comes_by_after_the_ego_is_never_cleared_on_its_straight_line():
    """A car 40 m from the crossing at 8 m/s passes it at 5 s, after an ego there at 2 s: it is
    not judged clear, however far its field then stays (it may turn towards the ego)."""
    table = straight_path()
    for shape in SHAPE_CODES.values():
        assert not step.clear_by_then(20.0, -40.0, 0.0, 8.0, math.pi / 2, table, 20, 2.0, 8.0,
                                      shape, FP)
