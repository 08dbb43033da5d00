"""The driving score (nuPlan's closed-loop form): each term by hand, and staged highway-env
episodes whose score is computed by hand."""

import numpy as np
import pytest

from apf_highway import score
from apf_highway.metrics import against_flow_m
from tests.test_metrics import _staged_crash

CLEAN = {"crashed_at_fault": False, "offroad": False, "against_flow_m": 0.0, "progress_m": 100.0,
         "reference_m": 100.0, "arrived": False, "ttc_ok": True, "mean_overspeed_mps": 0.0,
         "comfortable": True}


def test_a_clean_episode_scores_one_and_each_multiplier_zeroes_it():
    assert score.score(**CLEAN).value == 1.0
    for change in ({"crashed_at_fault": True}, {"offroad": True}, {"against_flow_m": 6.0},
                   {"progress_m": 19.9}):
        assert score.score(**{**CLEAN, **change}).value == 0.0, change
    assert score.score(**{**CLEAN, "against_flow_m": 2.0}).value == 0.5


def test_the_weighted_terms_by_hand():
    # progress 1/2, overspeed 1.115 m/s on average (half of 2.23), TTC breached, not comfortable
    terms = score.score(**{**CLEAN, "progress_m": 50.0, "mean_overspeed_mps": 1.115,
                           "ttc_ok": False, "comfortable": False})
    assert (terms.progress, terms.speed_limit, terms.ttc, terms.comfort) == (0.5, 0.5, 0.0, 0.0)
    assert terms.value == pytest.approx((5 * 0 + 5 * 0.5 + 4 * 0.5 + 2 * 0) / 16)
    assert score.score(**{**CLEAN, "mean_overspeed_mps": 3.0}).speed_limit == 0.0


def test_progress_ratio_follows_nuplans_floors_and_an_arrival_counts_in_full():
    assert score.progress_ratio(0.0, 0.0, False) == 1.0  # both floored at 0.1 m
    assert score.progress_ratio(-0.2, 50.0, False) == 0.0  # backwards beyond 0.1 m
    assert score.progress_ratio(300.0, 150.0, False) == 1.0
    assert score.progress_ratio(10.0, 150.0, True) == 1.0


def test_movement_against_the_lane_is_summed_over_one_second_windows():
    forward = np.full(20, 10.0)
    assert against_flow_m(forward, 0.1) == 0.0
    backing = np.concatenate([forward, np.full(10, -3.0), forward])  # 3 m back in 1 s
    assert against_flow_m(backing, 0.1) == pytest.approx(3.0)
    assert score.direction_multiplier(3.0) == 0.5
    assert against_flow_m(np.array([-1.0, -1.0]), 0.2) == pytest.approx(0.4)  # shorter than 1 s


def _staged(ego_speed, action=(0.0, 0.0), car=None):
    """A 6 s highway-fast-v0 episode (5 Hz, speed limit 30 m/s) driven by a fixed action, alone
    or with one car."""
    return _staged_crash(ego_speed, car or {"lane": 0, "s": 900.0, "speed": 20.0}, action)


@pytest.mark.episode
def test_staged_episodes_score_what_is_computed_by_hand():
    alone = _staged(20.0)  # 120 m of the limit's 180 m, no car near, constant speed
    assert (alone.route_progress_m, alone.limit_progress_m) == pytest.approx((120.0, 180.0))
    assert alone.comfortable and alone.ttc_ok and alone.mean_overspeed_mps == 0.0
    assert alone.score == pytest.approx((5 + 5 * 120 / 180 + 4 + 2) / 16)
    assert alone.score_pace == pytest.approx(alone.score)  # no car near: the pace is the limit
    fast = _staged(35.0)  # 5 m/s over the limit throughout: no speed-limit term
    assert fast.mean_overspeed_mps == pytest.approx(5.0)
    assert fast.score == pytest.approx((5 + 5 + 0 + 2) / 16)
    at_fault = _staged(25.0, car={"lane": 1, "s": 130.0, "speed": 5.0})
    assert at_fault.crashed_at_fault and at_fault.score == 0.0
    off_road = _staged(20.0, action=(0.0, 0.6))
    assert off_road.offroad and not off_road.crashed and off_road.score == 0.0
    stopped = _staged(10.0, action=(-1.0, 0.0))  # stops within about 2 s: under 20 % of 180 m
    assert stopped.route_progress_m < 0.2 * 180.0 and stopped.score == 0.0


def test_summary_gives_the_mean_score_with_its_interval_and_compare_a_paired_test():
    from scipy import stats

    from apf_highway.compare import paired_comparisons
    from apf_highway.exports import summarise

    a, b = [0.9, 0.8, 0.95, 0.7, 0.85], [0.6, 0.7, 0.5, 0.65, 0.8]
    rows = [{"controller": c, "env": "highway-v0", "density": 1.0, "params": "{}", "seed": k,
             "crashed": 0, "offroad": 0, "mean_speed_mps": 20.0, "score": v, "score_pace": v}
            for c, values in (("x", a), ("y", b)) for k, v in enumerate(values)]
    x = next(s for s in summarise(rows) if s["controller"] == "x")
    half = stats.t.ppf(0.975, 4) * np.std(a, ddof=1) / np.sqrt(5)
    assert (x["score"], x["score_ci_low"], x["score_ci_high"]) == pytest.approx(
        (np.mean(a), np.mean(a) - half, np.mean(a) + half))
    paired = next(r for r in paired_comparisons(rows, "y") if r["metric"] == "score")
    assert paired["mean_diff"] == pytest.approx(np.mean(a) - np.mean(b))
    assert paired["p_value"] == pytest.approx(stats.wilcoxon(np.subtract(a, b)).pvalue)


@pytest.mark.episode
def test_on_exit_v0_the_highway_past_the_exit_is_no_progress():
    """nuPlan's progress is along the expert's route: an ego that drives on past exit-v0's exit
    makes none beyond it (the exit road leaves the highway at 500 m)."""
    from apf_highway.episode import drive
    from apf_highway.highway import staged_scene
    from tests.test_metrics import ConstantDriver

    env, obs = staged_scene("exit-v0", (0, 350.0, 20.0), [], duration_s=10)
    dt = 1.0 / env.unwrapped.config["policy_frequency"]
    passed = drive(env, ConstantDriver((0.0, 0.0)), obs)  # 10 s at 20 m/s: 350 m to 550 m
    env.close()
    assert not passed.arrived and passed.distance_m == pytest.approx(200.0, abs=20.0 * dt)
    assert passed.route_progress_m == pytest.approx(150.0, abs=20.0 * dt)
    assert passed.progress_ratio == pytest.approx(passed.route_progress_m
                                                  / passed.limit_progress_m)
