"""The compiled per-step functions agree with the vectorised definitions and with hand results."""

import numpy as np
import pytest
from highway_env.road.lane import StraightLane
from hypothesis import example, given, settings
from hypothesis import strategies as st

from apf_highway import fields
from apf_highway.lane_frame import to_lane_frame
from apf_highway.params import ControllerParams, FieldParams, RoadParams
from apf_highway.scene import read_observation
from apf_highway.step import (
    Neighbours,
    following_limit,
    free_speed,
    is_safe,
    jerk_limited,
    lane_checks,
    lateral_jerk_rate,
    longitudinal,
    need_limit,
    observation_frame,
    obstacle_terms,
    path_terms,
    reverse_floor,
    steering_rate_limited,
    stop_gap,
    worst_case_need,
)

coord = st.floats(-60, 60, allow_nan=False)
speed = st.floats(-10, 35, allow_nan=False)
obstacle = st.tuples(coord, st.floats(-8, 8), speed, st.floats(-3, 3))
field_params = st.sampled_from([
    FieldParams(),
    FieldParams(buffer_s_m=0.0),  # no minimum buffer
    FieldParams(kv=0.0, length_m=0.0, width_m=0.0, buffer_d_m=0.0),  # point obstacles
    FieldParams(kv=1.2, rho0_m=20.0, centred_a_m=30.0, centred_b_m=3.0, eta_min=0.2),
])


def _reference(shape, s_ego, d_ego, lane_d, ego_v, obs_sd, obs_v, params):
    """eta and total force at the ego and the potential per lane centre, from `fields`."""
    geo = fields.geometry(shape, obs_v, ego_v, params)
    points = np.column_stack([np.full(len(lane_d) + 1, s_ego), np.r_[d_ego, lane_d]])
    r = points[:, None, :] - obs_sd[None, :, :]
    eta, grad = fields.obstacle_eta(r, geo, ego_v[0], params)
    force = fields.repulsive_force(eta[0], grad[0], params.k_rep).sum(axis=0)
    return eta[0], force, fields.repulsive_potential(eta[1:], params.k_rep).sum(axis=-1)


@settings(max_examples=300, deadline=None)
@given(shape=st.sampled_from(fields.SHAPES), params=field_params,
       cars=st.lists(obstacle, max_size=15), d_ego=st.floats(-2, 2),
       ego_vs=st.floats(0, 35), ego_vd=st.floats(-2, 2))
def test_obstacle_terms_match_the_vectorised_fields(shape, params, cars, d_ego, ego_vs, ego_vd):
    cars = np.array(cars, dtype=float).reshape(-1, 4)
    obs_sd, obs_v = cars[:, :2].copy(), cars[:, 2:].copy()
    lane_d = np.array([-4.0, 0.0, 4.0, 8.0])
    ego_v = np.array([ego_vs, ego_vd])
    eta, force, potential = obstacle_terms(
        fields.SHAPE_CODES[shape], 3.0, d_ego, lane_d, ego_v, obs_sd, obs_v, params.values)
    ref_eta, ref_force, ref_potential = _reference(shape, 3.0, d_ego, lane_d, ego_v, obs_sd,
                                                   obs_v, params)
    np.testing.assert_allclose(eta, ref_eta, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(force, ref_force, rtol=1e-7, atol=1e-7)
    np.testing.assert_allclose(potential, ref_potential, rtol=1e-7, atol=1e-9)


def test_path_terms_by_hand():
    """One car 30 m ahead (25 m bumper gap) 10 m/s slower in the ego's lane, one beside it."""
    fp, cp = FieldParams().values, ControllerParams().values  # 2 m short of the car, 0.3 m
    ego = np.zeros(2)
    obs_sd = np.array([[30.0, 0.0], [5.0, 4.0]])
    obs_v = np.array([[15.0, 0.0], [25.0, 0.0]])
    eta = np.array([0.5, 2.0])  # phi(0.5) = 2 (2 - 1) / 0.25 = 8; the car beside is outside
    push, need, stop = path_terms(ego, 25.0, obs_sd, obs_v, eta, 0.0, fp, cp)
    assert push == pytest.approx(-8.0)  # pushes the ego back (r_s < 0)
    assert need == pytest.approx(-(10.0**2) / (2 * (25.0 - 2.0)))
    # Worst case: the leader stops in 15^2 / 12 = 18.75 m, the ego needs 25^2 / (2 (23 + 18.75)).
    assert stop == pytest.approx(25.0**2 / (2 * (23.0 + 18.75)))
    # Towards the lane beside, its car 25 m ahead is in the path too (20 m bumper gap).
    _, need_beside, _ = path_terms(ego, 25.0, np.array([[25.0, 4.0]]), np.array([[20.0, 0.0]]),
                                eta[1:], 4.0, fp, cp)
    assert need_beside == pytest.approx(-(5.0**2) / (2 * (20.0 - 2.0)))
    # Not while the ego keeps its lane: 2 m of lateral gap puts that car out of the path.
    assert path_terms(ego, 25.0, np.array([[25.0, 4.0]]), np.array([[20.0, 0.0]]), eta[1:], 0.0,
                      fp, cp) == (0.0, 0.0, 0.0)
    # Opening the gap (the car ahead is faster) asks no braking.
    assert path_terms(ego, 10.0, obs_sd, obs_v, eta, 0.0, fp, cp)[1] == 0


@settings(max_examples=300, deadline=None)
@given(v_ego=st.floats(0.5, 40), v_leader=st.floats(0, 40), room=st.floats(0.1, 150),
       leader_brake=st.floats(1, 10))
def test_braking_at_the_worst_case_need_stops_the_ego_behind_a_leader_braking_hard(
        v_ego, v_leader, room, leader_brake):
    """Both cars braking from now on (the leader at leader_brake, the ego at the need, when that
    is no harder than the leader's): the gap beyond `room` [m] never closes, and reaches 0 as
    the ego stops. (A harder need means the ego closes too fast for the leader's stop to
    matter: the constant-speed need covers it.)"""
    need = worst_case_need(v_ego, v_leader, room, leader_brake)
    if need > leader_brake:
        return
    t = np.linspace(0.0, v_ego / need, 2001)
    t_l = np.minimum(t, v_leader / leader_brake)
    ego = v_ego * t - need * t * t / 2
    leader = v_leader * t_l - leader_brake * t_l * t_l / 2
    gap = room + leader - ego
    assert gap.min() >= -1e-6 * (1 + room + v_ego * v_ego)
    assert gap[-1] == pytest.approx(0.0, abs=1e-6 * (1 + room + v_ego * v_ego))


@settings(deadline=None)  # the first call compiles
@given(stop=st.floats(0, 50), engage=st.floats(0, 4.9))
def test_the_following_limit_falls_from_a_max_to_full_braking_then_emergency_braking(stop,
                                                                                      engage):
    params = ControllerParams(follow_engage_mps2=engage)
    cp, a_max, b_max = params.values, params.a_max_mps2, params.b_max_mps2
    b_emergency = params.b_emergency_mps2
    limit = following_limit(stop, cp)
    assert -b_emergency <= limit <= a_max
    assert following_limit(stop + 0.1, cp) <= limit  # never asks less as the need grows
    if stop <= engage:
        assert limit == a_max
    if stop <= b_max:
        assert limit >= -b_max  # beyond b_max only in an emergency
    if b_max <= stop <= b_emergency:
        assert limit == -stop  # as hard as the stop needs
    if stop >= b_emergency:
        assert limit == -b_emergency


@settings(deadline=None)  # the first call compiles
@given(need=st.floats(-20, 0), engage=st.floats(0.1, 4.9), ramp=st.booleans())
def test_the_braking_need_limits_the_command_continuously_with_the_ramp(need, engage, ramp):
    """Braking authority: beyond brake_engage the limit is the need itself; below it a_max
    without the ramp, and with it a limit that falls from a_max at no need to -brake_engage at
    brake_engage, continuous there and never rising as the need grows."""
    cp = ControllerParams(brake_engage_mps2=engage).values
    a_max = cp["a_max_mps2"]
    limit = need_limit(need, ramp, cp)
    assert need_limit(need - 0.01, ramp, cp) <= limit  # never asks less as the need grows
    if need < -engage:
        assert limit == need
    elif not ramp:
        assert limit == a_max
    else:
        assert -engage - 1e-9 <= limit <= a_max
        assert limit == pytest.approx(a_max + (a_max + engage) * need / engage)
    if ramp:  # continuous at the threshold
        assert need_limit(-engage + 1e-9, ramp, cp) == pytest.approx(
            need_limit(-engage - 1e-9, ramp, cp), abs=1e-6)
    assert need_limit(0.0, ramp, cp) == a_max


@settings(deadline=None)  # the first call compiles
@given(accel=st.floats(-5, 3), last=st.floats(-5, 3), urgent=st.booleans(),
       jerk=st.sampled_from([0.0, 1.0, 3.0]))
def test_the_jerk_limit_moves_the_command_at_most_its_rate_unless_braking_is_urgent(
        accel, last, urgent, jerk):
    dt = 1 / 15
    cp = ControllerParams(jerk_max_mps3=jerk).values
    need = -4.5 if urgent else -1.0  # urgent: beyond urgent_brake_mps2 (4)
    out = jerk_limited(accel, last, need, 0.0, dt, cp)
    assert jerk_limited(accel, last, 0.0, 5.0, dt, cp) == jerk_limited(accel, last, -4.5, 0.0,
                                                                      dt, cp)  # b_max stop too
    if jerk == 0:
        assert out == accel  # off: the command as it was
    elif urgent and accel < last - jerk * dt:
        assert out == accel  # braking that safety needs is never held back
    else:
        assert abs(out - last) <= jerk * dt + 1e-12
        assert out == accel or abs(out - last) == pytest.approx(jerk * dt)  # moves towards it
        assert (out - last) * (accel - last) >= 0


def test_observation_frame_matches_the_lane_objects():
    lane = StraightLane([10.0, -3.0], [110.0, 37.0], width=4.0)  # a slanted straight lane
    obs = np.array([[1, 50.0, 12.0, 24.0, 9.0, 0.94, 0.34],
                    [1, 20.0, 1.0, -3.0, 0.5, 1.0, 0.0],
                    [1, np.nan, 0.0, 0.0, 0.0, 1.0, 0.0],
                    [0, 5.0, 0.0, 0.0, 0.0, 1.0, 0.0],
                    [1, -15.0, -4.0, 2.0, 0.0, 1.0, 0.0]])
    ego_sd, ego_v, obs_sd, obs_v, position, heading, spd = observation_frame(
        obs, np.asarray(lane.start, float), np.asarray(lane.direction, float),
        np.asarray(lane.direction_lateral, float))
    # the Python reader refuses the NaN row (the controller checks before the kernel runs)
    ego_p, ego_vw, obs_p, obs_vw, ref_heading = read_observation(np.delete(obs, 2, axis=0))
    ref_sd, ref_v = to_lane_frame(lane, np.vstack([ego_p, obs_p]), np.vstack([ego_vw, obs_vw]))
    np.testing.assert_allclose(np.vstack([ego_sd, obs_sd]), ref_sd, atol=1e-12)
    np.testing.assert_allclose(np.vstack([ego_v, obs_v]), ref_v, atol=1e-12)
    np.testing.assert_allclose(ego_sd, lane.local_coordinates(ego_p), atol=1e-12)
    assert obs_sd.shape == (2, 2)  # the kernel drops the NaN row and the absent row
    assert heading == pytest.approx(ref_heading) and spd == pytest.approx(np.hypot(24.0, 9.0))
    np.testing.assert_array_equal(position, ego_p)


def test_lane_safety_and_free_speed_by_hand():
    inf = np.inf
    nb = Neighbours(gap_front=np.array([inf, 12.0, 12.0, 60.0]),
                    v_front=np.array([inf, 25.0, 10.0, 20.0]),
                    gap_rear=np.array([inf, inf, 30.0, 3.0]),
                    v_rear=np.array([0.0, 0.0, 25.0, 25.0]),
                    gap_oncoming=np.full(4, inf), v_oncoming=np.zeros(4))
    # 4 m + 0.8 s ahead, 0.5 s behind, 3 m/s^2, 80 m horizon
    cp_off = ControllerParams(worst_case_following=False).values
    # lane 1: 12 m < 4 + 0.8 x 25; lane 2: closing 15 m/s on 8 m of room; lane 3: 3 m behind.
    np.testing.assert_array_equal(is_safe(nb, 25.0, cp_off), [True, False, False, False])
    np.testing.assert_array_equal(is_safe(nb, 25.0, cp_off, True), [True, True, False, False])
    # per lane: FRONT_GAP, REAR_GAP, FRONT_CLOSING, REAR_CLOSING
    checks = [lane_checks(nb, j, 25.0, cp_off) for j in range(4)]
    np.testing.assert_array_equal(checks, [[True, True, True, True], [False, True, True, True],
                                           [False, True, False, True], [True, False, True, True]])
    # Worst case: behind lane 1's leader (25 m/s, 10 m of room) a stop takes
    # 625 / (2 (10 + 625 / 12)) = 5.03 m/s^2 > b_max = 5: no change starts there (one under way
    # goes on); lane 3's leader (20 m/s, 58 m) asks 625 / (2 (58 + 400 / 12)) = 3.4.
    cp = ControllerParams().values
    assert not lane_checks(nb, 1, 25.0, cp)[2] and lane_checks(nb, 1, 25.0, cp, True)[2]
    assert lane_checks(nb, 3, 25.0, cp)[2]
    # The free gap lies beyond the following gap (here the worst-case one, settled where the
    # stopping need is 4.5 + 3 x 0.5 / 8 = 4.6875): a leader at 25 m/s is followed at
    # 625 / 9.375 - 625 / 12 + 2 = 16.6 m, so lane 1's 12 m buy nothing; at 10 m/s,
    # 100 / 9.375 - 100 / 12 + 2 = 4.3 m.
    np.testing.assert_allclose(free_speed(nb, 30.0, cp), [
        30.0, 25.0, 10.0 + (12.0 - (100 / 9.375 - 100 / 12 + 2)) / 4, 30.0])
    # Without it, beyond `safe_gap_min_m` (4 m): 25 + 8 / 4 and 10 + 8 / 4.
    np.testing.assert_allclose(free_speed(nb, 30.0, cp_off), [30.0, 27.0, 12.0, 30.0])


@settings(deadline=None)  # the first call compiles
@given(v_a=st.floats(-3, 40), v_b=st.floats(-3, 40), gap_min=st.floats(0, 10),
       standstill=st.floats(0, 20), blend=st.floats(0, 10))
@example(v_a=0.0, v_b=0.0, gap_min=1.3622619857597997, standstill=5.453931848658338, blend=1.0)
def test_the_stop_gap_grows_towards_a_stopped_car_and_only_there(v_a, v_b, gap_min, standstill,
                                                                   blend):
    cp = ControllerParams(brake_gap_min_m=gap_min, standstill_gap_m=standstill,
                          standstill_blend_mps=blend).record[0]
    a, b = stop_gap(v_a, cp), stop_gap(v_b, cp)
    assert gap_min <= a <= max(gap_min, standstill)
    if v_a <= v_b:
        assert a >= b  # a slower car ahead asks as much or more
    if v_a >= blend:
        assert a == gap_min  # a moving car: the plain gap, as before
    if v_a <= 0 and blend > 0:
        assert a == max(gap_min, standstill)


def _floor(cars, cp=None):
    """`reverse_floor` for an ego at s = 0 in the lane centre; cars: (s, d, v_s) [m, m, m/s]."""
    cars = np.array(cars, dtype=float).reshape(-1, 3)
    obs_v = np.column_stack([cars[:, 2], np.zeros(len(cars))])
    return reverse_floor(np.zeros(2), cars[:, :2].copy(), obs_v, FieldParams().values,
                         (cp or ControllerParams()).values)


def test_the_ego_may_back_off_only_from_a_car_rolling_back_at_it_close_ahead():
    assert _floor([]) == 0.0
    assert _floor([(8.0, 0.0, -1.2)]) == -1.2  # 3 m bumper gap: as fast as it comes
    assert _floor([(8.0, 0.0, 0.0)]) == 0.0  # stopped
    assert _floor([(20.0, 0.0, -1.2)]) == 0.0  # 15 m away (ROLLBACK_RANGE_M is 8)
    assert _floor([(8.0, 3.5, -1.2)]) == 0.0  # in the next lane
    assert _floor([(8.0, 0.0, -20.0)]) == 0.0  # oncoming, not rolling back
    assert _floor([(8.0, 0.0, -1.2), (6.0, 0.0, 5.0)]) == 0.0  # the nearest car ahead moves on
    # A car 2.5 m behind (bumper gap): room 2.5 - 2 = 0.5 m, braked at 5 m/s^2: sqrt(5) at most.
    assert _floor([(8.0, 0.0, -2.5), (-7.5, 0.0, 0.0)]) == pytest.approx(-5 ** 0.5)
    assert _floor([(8.0, 0.0, -1.2), (-6.5, 0.0, 0.0)]) == 0.0  # 1.5 m behind: no room


@settings(deadline=None)  # the first call compiles
@given(need=st.floats(-20, 0), stop=st.floats(0, 20), v=st.floats(0, 35))
def test_braking_goes_beyond_b_max_only_in_an_emergency(need, stop, v):
    cp = ControllerParams()
    accel = longitudinal(v, 30.0, 0.0, need, stop, 0.0, 1 / 15, RoadParams().values, cp.values)
    assert accel >= -cp.b_emergency_mps2 and accel >= -v * 15 - 1e-9  # no reverse
    if need >= -cp.b_max_mps2 and stop <= cp.b_max_mps2:
        assert accel >= -cp.b_max_mps2
    if v * 15 >= cp.b_emergency_mps2:
        if need <= -cp.b_emergency_mps2 or stop >= cp.b_emergency_mps2:
            assert accel == -cp.b_emergency_mps2
        elif need < -cp.b_max_mps2:
            assert accel <= need


def test_backing_off_keeps_pace_with_the_car_rolling_back():
    cp, rp = ControllerParams().values, RoadParams().values
    stopped = longitudinal(0.0, 30.0, 0.0, 0.0, 0.0, 0.0, 1 / 15, rp, cp, -1.2)
    assert stopped < 0  # from a standstill, backwards
    assert longitudinal(-1.2, 30.0, 0.0, 0.0, 0.0, 0.0, 1 / 15, rp, cp, -1.2) == 0.0  # its pace
    assert longitudinal(-3.0, 30.0, 0.0, -4.0, 0.0, 0.0, 1 / 15, rp, cp, -1.2) > 0  # too fast


@settings(deadline=None)  # the first call compiles
@given(stop=st.floats(0, 50), cap=st.floats(0.5, 20))
def test_the_worst_case_braking_cap_bounds_only_the_following_limit(stop, cap):
    """follow_brake_max caps what the worst-case stop asks of the brakes, and it still never
    asks less as the stop grows; at or above b_emergency (20, the default) nothing changes."""
    capped = ControllerParams(follow_brake_max_mps2=cap).values
    stock = ControllerParams().values
    limit = following_limit(stop, capped)
    assert limit >= -cap - 1e-12
    assert limit >= following_limit(stop, stock)
    assert following_limit(stop + 0.1, capped) <= limit + 1e-12  # an ulp where two pieces meet
    if cap >= stock["b_emergency_mps2"]:
        assert limit == following_limit(stop, stock)
    if stop <= stock["follow_engage_mps2"]:
        assert limit == stock["a_max_mps2"]


@settings(deadline=None)  # the first call compiles
@given(accel=st.floats(-6, 3), last=st.floats(-5, 3), stop=st.floats(5, 20))
def test_a_worst_case_stop_past_b_max_is_never_jerk_limited_even_when_capped(accel, last, stop):
    """Capping the worst-case braking changes how hard, not how soon: past b_max it is braked
    at once (a spawn inside the gap with the leader braking is the case; held back to the jerk
    limit, the ego of tuning seed 13 at density 2 was hit at 1.5 s)."""
    dt = 1 / 15
    capped = ControllerParams(jerk_max_mps3=3.0, follow_brake_max_mps2=4.0).values
    out = jerk_limited(accel, last, 0.0, stop, dt, capped)
    if accel < last - 3.0 * dt:
        assert out == accel
    else:
        assert abs(out - last) <= 3.0 * dt + 1e-12


@settings(deadline=None)  # the first call compiles
@given(speed=st.floats(2, 40), prev=st.floats(-0.15, 0.15), wanted=st.floats(-0.785, 0.785),
       jerk=st.floats(0.5, 20))
def test_the_lateral_jerk_cap_keeps_the_bicycle_lateral_jerk_under_it(speed, prev, wanted, jerk):
    """highway-env's bicycle: lateral acceleration v * yaw rate, yaw rate v sin(beta) / (L/2),
    beta = atan(tan(delta) / 2). One capped step changes it by at most jerk * dt to first order
    (the cap uses the slope at 0; one step from within +-0.15 rad stays within +-0.22 rad,
    where the true slope is at most 3.1 % steeper) and
    never by more than the plain rate limit allows."""
    dt, length = 1 / 15, 5.0
    cp = ControllerParams(lat_jerk_max_mps3=jerk).values
    out = steering_rate_limited(wanted, prev, dt, cp, speed, length)
    plain = steering_rate_limited(wanted, prev, dt, ControllerParams().values, speed, length)
    assert abs(out - prev) <= abs(plain - prev) + 1e-12
    assert abs(out - prev) <= lateral_jerk_rate(speed, length, cp) * dt + 1e-12

    def lat_accel(delta):
        return speed * speed * np.sin(np.arctan(np.tan(delta) / 2)) / (length / 2)

    assert abs(lat_accel(out) - lat_accel(prev)) <= jerk * dt * 1.031
    assert (out - prev) * (wanted - prev) >= 0  # towards the command
