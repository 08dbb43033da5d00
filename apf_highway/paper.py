"""Reproduce the paper's Figures 2-6 on the point robot, with the numbers the paper lacks.

`run_paper(out)` reads the scenario file (the packaged `scenarios/paper.toml`, or one of yours),
runs every figure's variants,
and writes fig2.png ... fig6.png, kv_sweep.png, paper_metrics.csv and paper_metrics.md.
"""

from __future__ import annotations

import dataclasses
from importlib import resources
from pathlib import Path

import numpy as np

from apf_highway.errors import UsageError
from apf_highway.exports import atomic_save_figure, atomic_write_text, csv_text, markdown_table
from apf_highway.fields import SHAPES
from apf_highway.params import FieldParams
from apf_highway.pointrobot import Obstacle, Robot, path_metrics, simulate
from apf_highway.tomlfile import read_toml

DEFAULT_SCENARIOS = "paper.toml"
"""The paper's scenes, shipped in the package (`apf_highway/scenarios/`)."""
METRIC_COLUMNS = ("figure", "variant", "shape", "kv", "reached_goal", "collided",
                  "time_to_goal_s", "path_length_m", "min_clearance_m", "max_abs_curvature_1pm",
                  "mean_abs_curvature_1pm", "max_lateral_deviation_m")


def load_scenarios(path: Path | None = None) -> dict:
    """A scenario file as a dict: `path`, or the packaged scenes when None."""
    if path is None:
        with resources.as_file(resources.files("apf_highway").joinpath(
                "scenarios", DEFAULT_SCENARIOS)) as packaged:
            return read_toml(packaged, "scenario file")
    return read_toml(path, "scenario file")


MAX_STEPS = 1_000_000
"""The most time steps one point-robot run may take (t_max / dt)."""


def check_scenarios(data: dict, where: str = "scenario file") -> None:
    """Refuse a scenario file that cannot run, with one line: unknown or bad [robot] keys
    (dt > 0, t_max > 0, at most MAX_STEPS steps), no figures, a figure without id, obstacles
    or variants, an unknown shape, a K_v sweep naming a missing figure."""
    import math

    robot = data.get("robot", {})
    known = {f.name for f in dataclasses.fields(Robot)}
    unknown = set(robot) - known
    if unknown:
        raise UsageError(f"{where}: unknown [robot] key(s) {', '.join(sorted(unknown))}; "
                         f"valid: {', '.join(sorted(known))}")
    for key, value in robot.items():
        if isinstance(value, bool) or not isinstance(value, int | float) or not (
                math.isfinite(value) and value > 0):
            raise UsageError(f"{where}: [robot] {key} = {value!r} must be a number > 0")
    r = Robot(**robot)
    if r.t_max / r.dt > MAX_STEPS:
        raise UsageError(f"{where}: [robot] t_max / dt = {r.t_max / r.dt:g} steps; at most "
                         f"{MAX_STEPS}")
    for key in ("start", "goal"):
        if not (isinstance(data.get(key), list) and len(data[key]) == 2):
            raise UsageError(f"{where}: '{key}' must be a point [x, y]")
    figures = data.get("figure")
    if not isinstance(figures, list) or not figures:
        raise UsageError(f"{where}: no [[figure]] tables")
    for k, figure in enumerate(figures):
        for key in ("id", "title", "obstacles", "variants"):
            if key not in figure:
                raise UsageError(f"{where}: figure {figure.get('id', k + 1)} has no '{key}'")
        for variant in figure["variants"]:
            if variant.get("shape") not in SHAPES:
                raise UsageError(f"{where}: figure {figure['id']}: unknown shape "
                                 f"{variant.get('shape')!r}; valid: {', '.join(SHAPES)}")
            if "label" not in variant:
                raise UsageError(f"{where}: figure {figure['id']}: a variant has no 'label'")
    sweep = data.get("kv_sweep")
    if sweep and sweep.get("figure") not in {f["id"] for f in figures}:
        raise UsageError(f"{where}: kv_sweep names figure {sweep.get('figure')!r}, which is not "
                         "in the file")


def _field_params(base: dict, kv: float | None) -> FieldParams:
    known = {f.name for f in dataclasses.fields(FieldParams)}
    unknown = set(base) - known
    if unknown:
        raise UsageError(f"unknown [field] key(s) {', '.join(sorted(unknown))} in the scenario "
                         "file")
    if any(isinstance(v, bool) or not isinstance(v, int | float) for v in base.values()):
        raise UsageError("[field] values in the scenario file must be numbers")
    values = {k: float(v) for k, v in base.items()}
    if kv is not None:
        values["kv"] = float(kv)
    return FieldParams(**values)


def run_variant(data: dict, figure: dict, variant: dict) -> tuple[dict, object]:
    """Simulate one variant of one figure: (metrics row, trajectory)."""
    robot = Robot(**data.get("robot", {}))
    params = _field_params(data.get("field", {}), variant.get("kv"))
    obstacles = [Obstacle(p0=tuple(o["p0"]), v=tuple(o.get("v", (0.0, 0.0))),
                          radius=o.get("radius", 0.5),
                          waypoints=tuple(tuple(w) for w in o.get("waypoints", ())))
                 for o in figure["obstacles"]]
    traj = simulate(data["start"], data["goal"], obstacles, variant["shape"], params, robot)
    radii = np.array([o.radius for o in obstacles])
    row = {"figure": figure["id"], "variant": variant["label"], "shape": variant["shape"],
           "kv": params.kv, **path_metrics(traj, data["start"], data["goal"], radii)}
    return row, traj


def run_paper(out: Path, scenarios: Path | None = None) -> Path:
    """Run all figures and the K_v sweep; returns the path of paper_metrics.md."""
    from apf_highway import paper_plots

    data = load_scenarios(scenarios)
    check_scenarios(data, str(scenarios) if scenarios else "the packaged scenario file")
    for figure in data["figure"]:  # every field parameter set, before anything runs
        for variant in figure["variants"]:
            _field_params(data.get("field", {}), variant.get("kv"))
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    rows = []
    by_id = {}
    for figure in data["figure"]:
        by_id[figure["id"]] = figure
        runs = [run_variant(data, figure, v) for v in figure["variants"]]
        rows.extend(r for r, _ in runs)
        fig = paper_plots.figure_paths(data, figure, runs)
        atomic_save_figure(fig, out / f"{figure['id']}.png")
    sweep = data.get("kv_sweep")
    if sweep:
        figure = by_id[sweep["figure"]]
        sweep_rows = [run_variant(data, figure, {"label": f"K_v = {kv:g}",
                                                 "shape": "focal-relative", "kv": kv})[0]
                      for kv in sweep["kv"]]
        for r in sweep_rows:
            r["figure"] = f"{figure['id']}-sweep"
        rows.extend(sweep_rows)
        fig = paper_plots.kv_sweep(sweep_rows)
        atomic_save_figure(fig, out / "kv_sweep.png")
    atomic_write_text(out / "paper_metrics.csv", csv_text(rows, METRIC_COLUMNS))
    md = out / "paper_metrics.md"
    atomic_write_text(md, metrics_markdown(rows))
    return md


def metrics_markdown(rows: list[dict]) -> str:
    header = ["figure", "variant", "reached", "collided", "time s", "length m",
              "min clearance m", "max curvature 1/m", "mean curvature 1/m", "max lateral dev. m"]
    cells = [[r["figure"], r["variant"], "yes" if r["reached_goal"] else "no",
              "yes" if r["collided"] else "no", f"{r['time_to_goal_s']:.2f}",
              f"{r['path_length_m']:.2f}", f"{r['min_clearance_m']:.2f}",
              f"{r['max_abs_curvature_1pm']:.3f}", f"{r['mean_abs_curvature_1pm']:.3f}",
              f"{r['max_lateral_deviation_m']:.2f}"] for r in rows]
    return markdown_table(header, cells)
