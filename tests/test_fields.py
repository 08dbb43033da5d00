"""Physics of the field library: closed forms, gradients, boundary, continuity, K_v."""

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from apf_highway import fields
from apf_highway.params import FieldParams

POINT = FieldParams(length_m=0.0, width_m=0.0, buffer_s_m=0.0, buffer_d_m=0.0)
coord = st.floats(-40, 40, allow_nan=False)
speed = st.floats(-15, 15, allow_nan=False)


def _geo(shape, v_obs, v_ego, params=POINT):
    return fields.geometry(shape, np.array([v_obs]), np.array(v_ego), params)


@settings(max_examples=200, deadline=None)
@given(shape=st.sampled_from(fields.SHAPES), x=coord, y=coord, vx=speed, vy=speed,
       ex=speed, ey=speed)
def test_gradient_matches_central_difference(shape, x, y, vx, vy, ex, ey):
    geo = _geo(shape, (vx, vy), (ex, ey))
    r = np.array([[x, y]])
    assume(np.linalg.norm(r) > 0.5)
    _, grad = fields.shape_eta(r, geo)
    h = 1e-6
    for k in range(2):
        dr = np.zeros((1, 2))
        dr[0, k] = h
        fd = (fields.shape_eta(r + dr, geo)[0] - fields.shape_eta(r - dr, geo)[0]) / (2 * h)
        assert grad[0, k] == pytest.approx(fd[0], rel=1e-4, abs=1e-6)


@settings(max_examples=200, deadline=None)
@given(shape=st.sampled_from(fields.SHAPES), theta=st.floats(0, 2 * np.pi), vx=speed,
       vy=speed, ex=speed, ey=speed)
def test_eta_is_one_on_the_geometric_boundary(shape, theta, vx, vy, ex, ey):
    """Build the boundary point from the ellipse's own parametrisation, not from eta."""
    geo = _geo(shape, (vx, vy), (ex, ey))
    a, b = geo.a[0], geo.b[0]
    u = geo.axis[0]
    n = np.array([-u[1], u[0]])
    if geo.focal:
        e = geo.eccentricity[0]
        p = b**2 / a
        rho = p / (1 - e * np.cos(theta))  # polar equation about the focus
        r = rho * (np.cos(theta) * u + np.sin(theta) * n)
    else:
        r = a * np.cos(theta) * u + b * np.sin(theta) * n
    eta, _ = fields.shape_eta(r[None], geo)
    assert eta[0] == pytest.approx(1.0, rel=1e-9)


def test_circular_and_centred_agree_with_closed_forms():
    params = FieldParams(rho0_m=7.0, centred_a_m=9.0, centred_b_m=3.0, length_m=0, width_m=0)
    r = np.array([[3.0, 4.0], [-6.0, 1.0]])
    geo_c = fields.geometry("circular", np.zeros((2, 2)), np.zeros(2), params)
    np.testing.assert_allclose(fields.shape_eta(r, geo_c)[0], np.hypot(r[:, 0], r[:, 1]) / 7.0)
    v_obs = np.array([[0.0, 5.0], [0.0, 5.0]])  # major axis along +y
    geo_e = fields.geometry("centred-ellipse", v_obs, np.zeros(2), params)
    expected = np.sqrt((r[:, 1] / 9.0) ** 2 + (r[:, 0] / 3.0) ** 2)
    np.testing.assert_allclose(fields.shape_eta(r, geo_e)[0], expected)


def test_potential_and_force_zero_outside_and_continuous_at_boundary():
    eta = np.array([1.5, 1.0, 1.0 + 1e-9, 1.0 - 1e-9])
    U = fields.repulsive_potential(eta, 2.0)
    assert U[0] == 0.0 and U[1] == 0.0 and U[2] == 0.0
    assert U[3] == pytest.approx(0.0, abs=1e-15)
    phi = fields.repulsion_intensity(eta)
    assert phi[0] == 0.0 and phi[3] == pytest.approx(0.0, abs=1e-8)
    assert np.all(np.diff(fields.repulsive_potential(np.linspace(0.2, 0.999, 50), 1.0)) < 0)


def test_intensity_is_minus_dU_deta():
    eta = np.linspace(0.1, 0.99, 30)
    h = 1e-7
    dU = (fields.repulsive_potential(eta + h, 1.0) - fields.repulsive_potential(eta - h, 1.0))
    np.testing.assert_allclose(fields.repulsion_intensity(eta), -dU / (2 * h), rtol=1e-5)


@settings(max_examples=200, deadline=None)
@given(shape=st.sampled_from(fields.SHAPES), x=coord, y=coord, vx=speed, vy=speed)
def test_force_points_away_from_obstacle(shape, x, y, vx, vy):
    geo = _geo(shape, (vx, vy), (0.0, 0.0))
    r = np.array([[x, y]])
    assume(np.linalg.norm(r) > 0.1)
    eta, grad = fields.shape_eta(r, geo)
    force = fields.repulsive_force(eta, grad, 1.0)
    assert float(force[0] @ r[0]) >= 0.0


def test_focal_long_piece_points_along_relative_velocity_and_grows():
    """Reach of the field along +/- the relative velocity, for growing K_v and |v_rel|."""

    def reach(direction, kv, v_rel):
        params = FieldParams(kv=kv, length_m=0, width_m=0, buffer_s_m=0, buffer_d_m=0)
        geo = fields.geometry("focal-relative", np.array([[v_rel, 0.0]]), np.zeros(2), params)
        e, a = geo.eccentricity[0], geo.a[0]
        p = geo.b[0] ** 2 / a
        return p / (1 - e * direction)  # polar radius along +u (1) or -u (-1)

    assert reach(+1, 0.4, 10.0) > 5 * reach(-1, 0.4, 10.0)
    assert reach(+1, 0.4, 10.0) > reach(+1, 0.2, 10.0) > reach(+1, 0.0, 10.0)
    assert reach(+1, 0.4, 12.0) > reach(+1, 0.4, 8.0)
    # And eta itself: a point 30 m along +v_rel is inside, 30 m along -v_rel is outside.
    params = FieldParams(length_m=0, width_m=0, buffer_s_m=0, buffer_d_m=0)
    geo = fields.geometry("focal-relative", np.array([[-10.0, 0.0]]), np.zeros(2), params)
    eta, _ = fields.shape_eta(np.array([[-30.0, 0.0], [30.0, 0.0]]), geo)
    assert eta[0] < 1.0 < eta[1]


def test_relative_vs_obstacle_velocity_axis():
    """Same obstacle velocity, different ego velocity: only focal-relative turns its axis."""
    v_obs = np.array([[20.0, 0.0]])
    ego = np.array([20.0, 10.0])
    rel = fields.geometry("focal-relative", v_obs, ego, POINT)
    own = fields.geometry("focal-obstacle", v_obs, ego, POINT)
    assert rel.axis[0] == pytest.approx([0.0, -1.0])
    assert own.axis[0] == pytest.approx([1.0, 0.0])


def test_focal_degrades_gracefully_as_relative_speed_vanishes():
    r = np.array([[-8.0, 0.5]])
    etas = []
    for v in [1e-5, 1e-6, 0.0, -1e-6]:
        geo = _geo("focal-relative", (v, 0.0), (0.0, 0.0))
        eta, grad = fields.shape_eta(r, geo)
        assert np.all(np.isfinite(eta)) and np.all(np.isfinite(grad))
        etas.append(eta[0])
    assert max(etas) - min(etas) < 1e-3  # no jump through v_rel = 0
    geo0 = _geo("focal-relative", (0.0, 0.0), (0.0, 0.0))
    assert fields.shape_eta(r, geo0)[0][0] == pytest.approx(np.linalg.norm(r) / POINT.b_m)


def test_footprint_gap_and_next_lane_car_exerts_no_force():
    params = FieldParams()
    gap, jac = fields.footprint_gap(np.array([[-12.0, 0.0], [0.0, 4.0], [3.0, -1.0]]), params)
    np.testing.assert_allclose(gap, [[-7.0, 0.0], [0.0, 2.0], [0.0, 0.0]])
    np.testing.assert_allclose(jac, [[1, 0], [0, 1], [0, 0]])
    for shape in fields.SHAPES:
        if shape == "circular":
            continue  # its radius is isotropic by definition; see the controller's lane rule
        v_obs = np.array([[25.0, 0.0]])
        geo = fields.geometry(shape, v_obs, np.array([25.0, 0.0]), params)
        eta, _ = fields.obstacle_eta(np.array([[0.0, 4.0]]), geo, 25.0, params)
        assert eta[0] >= 1.0, shape


def test_buffer_repels_a_same_speed_car_right_ahead():
    """v_rel = 0 shrinks the focal field to a circle of radius b; the buffer covers a 10 m gap."""
    params = FieldParams()
    v = np.array([[25.0, 0.0]])
    geo = fields.geometry("focal-relative", v, np.array([25.0, 0.0]), params)
    r = np.array([[-15.0, 0.0]])  # ego 15 m behind (centres), gap 10 m
    eta_shape, _ = fields.shape_eta(fields.footprint_gap(r, params)[0], geo)
    eta, grad = fields.obstacle_eta(r, geo, 25.0, params)
    assert eta_shape[0] > 1.0 > eta[0]
    assert grad[0, 0] < 0  # eta grows going backwards: the force pushes the ego back


def test_contact_is_finite():
    params = FieldParams()
    geo = fields.geometry("focal-relative", np.array([[20.0, 0.0]]), np.array([25.0, 0]), params)
    eta, grad = fields.obstacle_eta(np.array([[-1.0, 0.0]]), geo, 25.0, params)
    assert eta[0] == params.eta_min
    assert np.all(np.isfinite(fields.repulsive_force(eta, grad, params.k_rep)))


def test_broadcasts_over_several_ego_positions():
    params = FieldParams()
    v_obs = np.array([[20.0, 0.0], [22.0, 0.0], [25.0, 0.0]])
    geo = fields.geometry("focal-relative", v_obs, np.array([25.0, 0.0]), params)
    r = np.random.default_rng(0).normal(0, 10, size=(4, 3, 2))
    eta, grad = fields.obstacle_eta(r, geo, 25.0, params)
    assert eta.shape == (4, 3) and grad.shape == (4, 3, 2)
    for i in range(4):
        e1, g1 = fields.obstacle_eta(r[i], geo, 25.0, params)
        np.testing.assert_allclose(eta[i], e1)
        np.testing.assert_allclose(grad[i], g1)


@pytest.mark.parametrize("shape", fields.SHAPES)
def test_drawn_boundary_lies_on_eta_one(shape):
    geo = _geo(shape, (4.0, 1.0), (1.0, -2.0))
    eta, _ = fields.shape_eta(fields.boundary(geo, 0), geo)
    np.testing.assert_allclose(eta, 1.0, rtol=1e-9)
