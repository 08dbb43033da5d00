"""The compiled per-step functions agree with the vectorised definitions and with hand results."""

import numpy as np
import pytest
from highway_env.road.lane import StraightLane
from hypothesis import given, settings
from hypothesis import strategies as st

from apf_highway import fields
from apf_highway.lane_frame import to_lane_frame
from apf_highway.params import ControllerParams, FieldParams
from apf_highway.scene import read_observation
from apf_highway.step import (
    Neighbours,
    free_speed,
    is_safe,
    lane_checks,
    observation_frame,
    obstacle_terms,
    path_terms,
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
    push, need = path_terms(ego, 25.0, obs_sd, obs_v, eta, 0.0, fp, cp)
    assert push == pytest.approx(-8.0)  # pushes the ego back (r_s < 0)
    assert need == pytest.approx(-(10.0**2) / (2 * (25.0 - 2.0)))
    # Towards the lane beside, its car 25 m ahead is in the path too (20 m bumper gap).
    _, need_beside = path_terms(ego, 25.0, np.array([[25.0, 4.0]]), np.array([[20.0, 0.0]]),
                                eta[1:], 4.0, fp, cp)
    assert need_beside == pytest.approx(-(5.0**2) / (2 * (20.0 - 2.0)))
    # Not while the ego keeps its lane: 2 m of lateral gap puts that car out of the path.
    assert path_terms(ego, 25.0, np.array([[25.0, 4.0]]), np.array([[20.0, 0.0]]), eta[1:], 0.0,
                      fp, cp) == (0.0, 0.0)
    # Opening the gap (the car ahead is faster) asks no braking.
    assert path_terms(ego, 10.0, obs_sd, obs_v, eta, 0.0, fp, cp)[1] == 0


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
    ego_p, ego_vw, obs_p, obs_vw, ref_heading = read_observation(obs)
    ref_sd, ref_v = to_lane_frame(lane, np.vstack([ego_p, obs_p]), np.vstack([ego_vw, obs_vw]))
    np.testing.assert_allclose(np.vstack([ego_sd, obs_sd]), ref_sd, atol=1e-12)
    np.testing.assert_allclose(np.vstack([ego_v, obs_v]), ref_v, atol=1e-12)
    np.testing.assert_allclose(ego_sd, lane.local_coordinates(ego_p), atol=1e-12)
    assert obs_sd.shape == (2, 2)  # the NaN row and the absent row are dropped
    assert heading == pytest.approx(ref_heading) and spd == pytest.approx(np.hypot(24.0, 9.0))
    np.testing.assert_array_equal(position, ego_p)


def test_lane_safety_and_free_speed_by_hand():
    inf = np.inf
    nb = Neighbours(gap_front=np.array([inf, 12.0, 12.0, 60.0]),
                    v_front=np.array([inf, 25.0, 10.0, 20.0]),
                    gap_rear=np.array([inf, inf, 30.0, 3.0]),
                    v_rear=np.array([0.0, 0.0, 25.0, 25.0]))
    cp = ControllerParams().values  # 4 m + 0.8 s ahead, 0.5 s behind, 3 m/s^2, 80 m horizon
    # lane 1: 12 m < 4 + 0.8 x 25; lane 2: closing 15 m/s on 8 m of room; lane 3: 3 m behind.
    np.testing.assert_array_equal(is_safe(nb, 25.0, cp), [True, False, False, False])
    np.testing.assert_array_equal(is_safe(nb, 25.0, cp, True), [True, True, False, False])
    # per lane: FRONT_GAP, REAR_GAP, FRONT_CLOSING, REAR_CLOSING
    checks = [lane_checks(nb, j, 25.0, cp) for j in range(4)]
    np.testing.assert_array_equal(checks, [[True, True, True, True], [False, True, True, True],
                                           [False, True, False, True], [True, False, True, True]])
    np.testing.assert_allclose(free_speed(nb, 30.0, cp), [30.0, 27.0, 12.0, 30.0])
