"""apf_highway.tools.crossing_blocked --holders: which cars hold a route ego, on staged scenes."""

import numpy as np
from experiment_scripts import load

from apf_highway.controller import APFController
from apf_highway.highway import staged_route_scene
from apf_highway.params import Params

RING_EGO = (("ex", "ee", 1), 10.0, 8.0)  # on the ring's inner lane at 8 m/s


def holder_lines(wreck_lane, wreck_s, params=None):
    env, obs = staged_route_scene("roundabout-v0", RING_EGO, [(wreck_lane, wreck_s, 0.0, None)],
                                  {"duration": 20})
    try:
        driver = APFController("focal-relative", params)
        driver.reset(env)
        return load("crossing_blocked").holders(driver, np.asarray(obs, dtype=np.float64))
    finally:
        env.close()


def test_a_wreck_on_the_path_is_the_holder_and_leaves_no_pass_beside_it():
    """A wreck 15 m ahead in the ego's lane, the ego on the ring at 8 m/s: the one holder, its
    footprint overlapping the ego's across (a negative gap) at every offset within the lane."""
    (line,) = holder_lines(("ex", "ee", 1), 25.0)
    assert "standing, gap across -" in line and line.endswith("pass offset +0.0 m")


def test_a_wreck_in_the_other_ring_lane_holds_no_one():
    """A wreck in the ring's outer lane, round the curve ahead: none in the path's frame; in
    the straight frames of the curve's samples it holds the ego."""
    assert holder_lines(("ee", "nx", 0), 5.0) == []
    straight = Params().with_overrides({"routes.standing_mps": 0.0})
    assert len(holder_lines(("ee", "nx", 0), 5.0, straight)) == 1
