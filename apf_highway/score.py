"""One driving score per episode in the form of nuPlan's closed-loop score (CLS).

nuPlan scores a scenario as a product of multipliers (each 0, 0.5 or 1) times a weighted mean of
terms in [0, 1] (nuplan-devkit `docs/metrics_description.md`, `nuplan_metrics_aggeregation.md`):

    score = no_at_fault x drivable x direction x making_progress
            x (5 ttc + 5 progress + 4 speed_limit + 2 comfort) / 16

Every term here is computed from the simulator's ground truth (`metrics.MetricsRecorder`);
docs/metrics.md sets each beside nuPlan's definition and says where they differ.
"""

from __future__ import annotations

from dataclasses import dataclass

WEIGHTS = {"ttc": 5.0, "progress": 5.0, "speed_limit": 4.0, "comfort": 2.0}
"""nuPlan's weights of the averaged terms."""
MIN_PROGRESS_RATIO = 0.2
"""`ego_is_making_progress`: the progress ratio below which the score is 0."""
PROGRESS_FLOOR_M = 0.1
"""nuPlan's `score_progress_threshold` [m]: both progresses are floored at it."""
DIRECTION_WINDOW_S = 1.0
"""`driving_direction_compliance`'s time horizon [s]: movement against the lane is summed
over windows of this length."""
DIRECTION_COMPLIANT_M = 2.0
"""Against the lane's direction by less than this in a window: multiplier 1 [m]."""
DIRECTION_VIOLATION_M = 6.0
"""... by less than this: 0.5; by more: 0 [m]."""
MAX_OVERSPEED_MPS = 2.23
"""`speed_limit_compliance`'s `max_overspeed_value_threshold` [m/s] (5 mph)."""


@dataclass(frozen=True)
class Score:
    """The terms of one episode's score and the score itself, each in [0, 1]."""

    no_at_fault: float
    drivable: float
    direction: float
    making_progress: float
    ttc: float
    progress: float
    speed_limit: float
    comfort: float

    @property
    def value(self) -> float:
        """The multipliers' product times the weighted mean of the terms."""
        weighted = sum(w * getattr(self, name) for name, w in WEIGHTS.items())
        return (self.no_at_fault * self.drivable * self.direction * self.making_progress
                * weighted / sum(WEIGHTS.values()))


def progress_ratio(progress_m: float, reference_m: float, arrived: bool) -> float:
    """nuPlan's ego-to-expert progress ratio, with `reference_m` [m] in the expert's place:
    min(1, max(progress, 0.1 m) / max(reference, 0.1 m)); 0 for an ego that went backwards by
    more than 0.1 m; 1 for an episode that reached its destination."""
    if arrived:
        return 1.0
    if progress_m < -PROGRESS_FLOOR_M:
        return 0.0
    return min(1.0, max(progress_m, PROGRESS_FLOOR_M) / max(reference_m, PROGRESS_FLOOR_M))


def direction_multiplier(against_flow_m: float) -> float:
    """`driving_direction_compliance` from the largest movement against the ego's lane within
    one window [m]: 1 below 2 m, 0.5 below 6 m, else 0."""
    if against_flow_m < DIRECTION_COMPLIANT_M:
        return 1.0
    return 0.5 if against_flow_m < DIRECTION_VIOLATION_M else 0.0


def speed_limit_term(mean_overspeed_mps: float) -> float:
    """`speed_limit_compliance` from the time-mean of max(0, speed - limit) over the episode
    [m/s]: 1 - mean / 2.23 m/s, floored at 0 (nuPlan: the overspeed's integral over 2.23 m/s x
    the scenario's duration)."""
    return max(0.0, 1.0 - mean_overspeed_mps / MAX_OVERSPEED_MPS)


def score(*, crashed_at_fault: bool, offroad: bool, against_flow_m: float, progress_m: float,
          reference_m: float, arrived: bool, ttc_ok: bool, mean_overspeed_mps: float,
          comfortable: bool) -> Score:
    """The score's terms of one episode (see the module docstring); progress [m] against the
    reference progress [m]."""
    ratio = progress_ratio(progress_m, reference_m, arrived)
    return Score(
        no_at_fault=0.0 if crashed_at_fault else 1.0,
        drivable=0.0 if offroad else 1.0,
        direction=direction_multiplier(against_flow_m),
        making_progress=1.0 if ratio >= MIN_PROGRESS_RATIO else 0.0,
        ttc=1.0 if ttc_ok else 0.0,
        progress=ratio,
        speed_limit=speed_limit_term(mean_overspeed_mps),
        comfort=1.0 if comfortable else 0.0,
    )
