"""Figures of the paper reproduction, in the paper's colour code: start green, goal red,
highlighted obstacle blue (its field ellipse drawn at a few instants, obstacle at the focus),
other obstacles pink, robot path magenta."""

from __future__ import annotations

import numpy as np

from apf_highway import fields
from apf_highway.plotting import subplots

PATH_COLOURS = ("magenta", "darkviolet", "deeppink")
ELLIPSE_INSTANTS = 4


def _scene(ax, data, figure, traj, colour, label, draw_obstacles=True):
    hi = figure.get("highlight", 0)
    if draw_obstacles:
        for j in range(traj.obstacles.shape[1]):
            track = traj.obstacles[:, j]
            colour_j = "tab:blue" if j == hi else "hotpink"
            ax.plot(track[:, 0], track[:, 1], ":", color=colour_j, lw=0.8)
            ax.plot(*track[-1], "o", color=colour_j, ms=6)
            if np.allclose(track[0], track[-1]):
                continue
            ax.plot(*track[0], "o", color=colour_j, ms=4, alpha=0.4)
    steps = np.linspace(0, len(traj.t) - 1, ELLIPSE_INSTANTS + 1).astype(int)[:-1]
    for k in steps:
        centre = traj.obstacles[k, hi]
        ring = centre + fields.boundary(traj.geometries[k], hi)
        ax.plot(ring[:, 0], ring[:, 1], "-", color=colour, lw=0.7, alpha=0.6)
        ax.plot(*centre, "o", color="tab:blue", ms=3)
        ax.plot(*traj.p[k], "o", color=colour, ms=3)
    ax.plot(traj.p[:, 0], traj.p[:, 1], "-", color=colour, lw=1.8, label=label)
    ax.plot(*data["start"], "o", color="green", ms=9)
    ax.plot(*data["goal"], "o", color="red", ms=9)
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(alpha=0.25)


def figure_paths(data: dict, figure: dict, runs: list) -> object:
    """One panel per variant, or all variants overlaid when figure.overlay is true."""
    overlay = figure.get("overlay", False)
    panels = 1 if overlay else len(runs)
    fig, axes = subplots(1, panels, figsize=(6.5 * panels, 4.2) if not overlay else (11, 3.6),
                             squeeze=False)
    for i, (row, traj) in enumerate(runs):
        ax = axes[0, 0 if overlay else i]
        label = f"{row['variant']}: {row['path_length_m']:.1f} m" + (
            "" if row["reached_goal"] else " (goal not reached)") + (
            " COLLIDED" if row["collided"] else "")
        _scene(ax, data, figure, traj, PATH_COLOURS[i % len(PATH_COLOURS)], label,
               draw_obstacles=not overlay or i == 0)
        ax.set_title(figure["title"] if overlay else row["variant"], fontsize=9)
        ax.legend(fontsize=7, loc="upper left")
    fig.suptitle(f"{figure['id']}: {figure['title']}", fontsize=10)
    fig.tight_layout()
    return fig


def kv_sweep(rows: list[dict]) -> object:
    """Path length, clearance and curvature against K_v."""
    kv = np.array([r["kv"] for r in rows])
    fig, axes = subplots(1, 4, figsize=(15, 3.2))
    for ax, (key, title) in zip(axes, [
            ("path_length_m", "path length [m]"), ("min_clearance_m", "min clearance [m]"),
            ("max_abs_curvature_1pm", "max |curvature| [1/m]"),
            ("max_lateral_deviation_m", "max lateral deviation [m]")], strict=True):
        ax.plot(kv, [r[key] for r in rows], "o-", color="magenta")
        ax.set_xlabel("K_v")
        ax.set_title(title, fontsize=9)
        ax.grid(alpha=0.3)
    fig.tight_layout()
    return fig
