"""The crossing-traffic field on a staged roundabout entry, as the route step evaluates it: for
each shape, the region of the ground where a car circulating towards the ego's entry has eta < 1
(each point judged as the ego would be there: moving along its path at its speed now, in the
frame of the nearest path sample), the path ahead, the first path sample inside the field and the
point the ego holds short of (the ring lane's start). One panel per shape, the same instant.

    python experiments/studies/crossing_figure.py [--out docs/crossing/field.png] [--t 0.6]
"""

import argparse
import math
import sys
from pathlib import Path

import numpy as np

from apf_highway import step
from apf_highway.controller import APFController
from apf_highway.fields import SHAPE_CODES, SHAPES
from apf_highway.highway import staged_route_scene
from apf_highway.params import Params
from apf_highway.plotting import subplots

DT_S = 1 / 15  # the policy period the controller runs at on roundabout-v0 [s]
EGO = (("ser", "ses", 0), 125.0, 8.0)
CAR = (("we", "sx", 1), 10.0, 10.0, "exr")  # the staged test's 10 m/s circulating car


def snapshot(t_s: float):
    """The staged scene driven by focal-relative up to t_s: (observation, route table)."""
    env, obs = staged_route_scene("roundabout-v0", EGO, [CAR], {"duration": 20})
    driver = APFController("focal-relative")
    driver.reset(env)
    core = env.unwrapped
    while core.time < t_s - 1e-9:
        obs, *_ = env.step(driver.act(obs))
    return np.asarray(obs, dtype=np.float64), driver.route.table


def field_on_grid(obs, table, shape: str, xs, ys) -> np.ndarray:
    """eta of the car (observation row 1) at each grid point, as `step.conflicts` judges path
    samples."""
    params = Params()
    fp = params.field.record[0]
    ex, ey, evx, evy = obs[0, 1:5]
    *_, v_s, _, _, buffer_s = step.route_frame(obs, table, -1, fp, params.controller.record[0])
    ox, oy, ovx, ovy = obs[1, 1] + ex, obs[1, 2] + ey, obs[1, 3] + evx, obs[1, 4] + evy
    o_heading = math.atan2(obs[1, 6], obs[1, 5])
    eta = np.empty((len(ys), len(xs)))
    for i, y in enumerate(ys):
        for k, x in enumerate(xs):
            j, _, _ = step.path_coords(x, y, table, -1)
            h, c, s = table[j, [step.PATH_HEADING, step.PATH_COS, step.PATH_SIN]]
            rs, rd, vs, vd = step.in_frame(ox, oy, ovx, ovy, x, y, c, s)
            geo = step.one_geometry(SHAPE_CODES[shape], vs, vd, v_s, 0.0, fp)
            eta[i, k] = step.crossing_eta(rs, rd, o_heading - h, geo, buffer_s, fp)
    return eta


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("docs/crossing/field.png"))
    parser.add_argument("--t", type=float, default=0.6, help="time of the snapshot [s]")
    args = parser.parse_args()
    obs, table = snapshot(args.t)
    ex, ey = obs[0, 1:3]
    xs, ys = np.linspace(ex - 30, ex + 30, 121), np.linspace(ey - 45, ey + 8, 107)
    params = Params()
    fig, axes = subplots(1, len(SHAPES), figsize=(4 * len(SHAPES), 4.6), sharey=True)
    for ax, shape in zip(axes, SHAPES, strict=True):
        eta = field_on_grid(obs, table, shape, xs, ys)
        ax.contourf(xs, ys, eta, levels=[0.0, 1.0], colors=["tab:red"], alpha=0.25)
        ax.contour(xs, ys, eta, levels=[1.0], colors=["tab:red"], linewidths=1)
        ax.plot(table[:, 0], table[:, 1], color="0.6", lw=1, label="ego's path")
        ax.plot(*obs[0, 1:3], "ks", label="ego")
        ax.plot(obs[1, 1] + ex, obs[1, 2] + ey, "o", color="tab:red", label="car")
        ax.arrow(obs[1, 1] + ex, obs[1, 2] + ey, obs[1, 3] + obs[0, 3], obs[1, 4] + obs[0, 4],
                 color="tab:red", width=0.15)
        conflict = _first_conflict(obs, table, shape, params)
        if conflict is not None:
            ax.plot(*conflict[:2], "x", color="k", ms=9, label="first path sample inside")
            ax.plot(*conflict[2:], "+", color="k", ms=12, mew=2, label="ego's centre stops by")
        ax.set_title(f"{shape}: {'yield' if conflict is not None else 'go'}")
        ax.set_xlim(xs[0], xs[-1])
        ax.set_ylim(ys[-1], ys[0])  # highway-env's y grows downwards on screen
        ax.set_aspect("equal")
        ax.set_xlabel("x [m]")
    axes[0].set_ylabel("y [m]")
    axes[0].legend(loc="lower left", fontsize=7)
    fig.suptitle(f"roundabout-v0 entry, staged car at 10 m/s, t = {args.t:g} s: where the car's "
                 "field has eta < 1 (each point judged as the route step judges its path)",
                 fontsize=9)
    fig.tight_layout()
    args.out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.out, dpi=110)
    print(f"wrote {args.out}")
    return 0


def _first_conflict(obs, table, shape, params):
    """(x, y of the first path sample inside the car's field, x, y of the point held short of)
    by `step.conflicts` with this observation (ego and car only), or None."""
    fp, rp, cp = (params.field.record[0], params.road.record[0],
                  params.controller.record[0])
    j_e, s_e, _, h_e, v_s, v_d, j_end, buffer_s = step.route_frame(obs, table, -1, fp, cp)
    v_top = step.route_speed(table, j_e, j_end, s_e, cp["v_des_mps"], cp)
    t_at, v_at = step.arrival_plan(table, j_e, j_end, s_e, v_s, v_top, DT_S, rp, cp)
    _, _, _, hold, _ = step.conflicts(obs[:2], table, j_e, j_end, s_e, v_s, v_d, h_e, t_at,
                                      v_at, SHAPE_CODES[shape], fp, rp, cp)
    if not math.isfinite(hold):
        return None
    eta = [step.crossing_eta(*_frame(obs, table, j, v_s, shape, fp, buffer_s))
           for j in range(j_e + 1, j_end + 1)]
    first = j_e + 1 + int(np.argmax(np.array(eta) < 1.0))
    k_hold = int(np.searchsorted(table[:, step.PATH_S], s_e + hold))
    return (*table[first, :2], *table[k_hold, :2])


def _frame(obs, table, j, v_s, shape, fp, buffer_s):
    ex, ey, evx, evy = obs[0, 1:5]
    ox, oy, ovx, ovy = obs[1, 1] + ex, obs[1, 2] + ey, obs[1, 3] + evx, obs[1, 4] + evy
    h, c, s = table[j, [step.PATH_HEADING, step.PATH_COS, step.PATH_SIN]]
    rs, rd, vs, vd = step.in_frame(ox, oy, ovx, ovy, table[j, 0], table[j, 1], c, s)
    geo = step.one_geometry(SHAPE_CODES[shape], vs, vd, v_s, 0.0, fp)
    return rs, rd, math.atan2(obs[1, 6], obs[1, 5]) - h, geo, buffer_s, fp


if __name__ == "__main__":
    sys.exit(main())
