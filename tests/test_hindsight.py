"""hindsight: the braking profiles are the integrals of their accelerations, and a replay tells
a leader that comfortable braking cannot stay behind from one that braking at the road's limit
can."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from apf_highway import hindsight
from apf_highway.episode import drive
from apf_highway.highway import staged_scene


def _integrated(accel, v0, t_end, dt=1e-4):
    """Distance [m] after t_end [s] from v0 [m/s] under accel(t) [m/s^2], the speed held at 0."""
    s, v = 0.0, v0
    for t in np.arange(0.0, t_end, dt):
        v_next = max(v + accel(t + dt / 2) * dt, 0.0)
        s += (v + v_next) / 2 * dt
        v = v_next
    return s


@settings(max_examples=25, deadline=None)
@given(v0=st.floats(0.5, 30.0), decel=st.floats(1.0, 8.0), jerk=st.floats(1.0, 20.0),
       t=st.floats(0.0, 6.0))
def test_each_profile_is_the_integral_of_its_acceleration(v0, decel, jerk, t):
    steady = hindsight.constant_braking(decel)
    ramped = hindsight.jerk_limited_braking(decel, jerk)
    assert steady(t, v0) == pytest.approx(_integrated(lambda _: -decel, v0, t), abs=1e-2)
    assert ramped(t, v0) == pytest.approx(
        _integrated(lambda u: -min(jerk * u, decel), v0, t), abs=1e-2)
    assert ramped(t, v0) >= steady(t, v0) - 1e-9  # the ramp brakes less


class _Brake:
    """Full braking from the first step."""

    def reset(self, env) -> None:
        self.action = np.array([-1.0, 0.0], dtype=np.float32)

    def act(self, obs) -> np.ndarray:
        return self.action


def test_a_leader_braking_hard_fifteen_metres_ahead_leaves_no_comfortable_stop():
    """25 m/s, 15 m of bumper gap behind a car that brakes at 6 m/s^2 to a stop (in 52 m):
    braking at 6, or at the ego's own 5 (62.5 m, what it does here), stops behind it; within
    nuPlan's bounds the deceleration grows at 4.13 m/s^3 to 4.05 m/s^2 and the stop takes 89 m."""
    env, obs = staged_scene("highway-v0", (1, 100.0, 25.0), [(1, 120.0, 25.0)], duration_s=6)
    env.unwrapped.road.vehicles[-1].target_speed = 0.0
    recording = hindsight.Recording()
    drive(env, _Brake(), obs, recording)
    core = env.unwrapped
    leader = recording.car_ahead(core.vehicle, core.road.vehicles)
    env.close()
    assert leader is core.road.vehicles[-1] and leader.speed < 0.5
    assert not core.vehicle.crashed and recording.track[-1][0] > 5.0  # the replay saw the stop
    gentle = hindsight.COMFORTABLE_BRAKING
    assert hindsight.braked_into(recording, core.vehicle, leader, gentle)
    assert not hindsight.braked_into(recording, core.vehicle, leader,
                                     hindsight.constant_braking(6.0))


def test_a_car_braking_at_six_closes_on_a_comfortable_ego_only_when_near():
    """25 m/s both: a stop within nuPlan's bounds takes 89 m, the leader's at 6 m/s^2 52 m."""
    gentle = hindsight.COMFORTABLE_BRAKING
    hard = hindsight.constant_braking(6.0)
    assert gentle(60.0, 25.0) == pytest.approx(89.3, abs=0.1)
    assert hindsight.closes(15.0, 25.0, gentle, 25.0, hard)
    assert not hindsight.closes(40.0, 25.0, gentle, 25.0, hard)
    assert not hindsight.closes(0.5, 25.0, hard, 25.0, hard)  # the same brakes keep the gap
    assert hindsight.closes(0.5, 25.0, hard, 24.0, hard)  # closing at 1 m/s, 0.5 s to go


def test_a_recording_that_ends_while_the_gap_still_closes_is_undecided():
    """The scene above, its recording cut 1 s in (as an episode ends at the ego's crash): the
    comfortable replay is still closing on the leader then, so the replay cannot tell."""
    env, obs = staged_scene("highway-v0", (1, 100.0, 25.0), [(1, 120.0, 25.0)], duration_s=6)
    env.unwrapped.road.vehicles[-1].target_speed = 0.0
    recording = hindsight.Recording()
    drive(env, _Brake(), obs, recording)
    core = env.unwrapped
    ego, leader = core.vehicle, core.road.vehicles[-1]
    env.close()
    recording.track = [frame for frame in recording.track if frame[0] <= 1.0]
    assert hindsight.braked_into(recording, ego, leader, hindsight.COMFORTABLE_BRAKING) is None
    # braking at 6 keeps the 15 m: the gap is not closing when the recording ends
    assert hindsight.braked_into(recording, ego, leader, hindsight.constant_braking(6.0)) is False
