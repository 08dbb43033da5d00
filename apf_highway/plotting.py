"""Figures from data. Nothing here plots on import, touches pyplot's global state or calls
plt.show(); each function takes data and returns a matplotlib `Figure` (not registered with
pyplot, so it needs no display and no closing: `fig.savefig` renders it with Agg)."""

from __future__ import annotations

import json
from collections import defaultdict

import numpy as np
from matplotlib.figure import Figure

COLOURS = {"circular": "tab:gray", "centred-ellipse": "tab:blue", "focal-obstacle": "tab:orange",
           "focal-relative": "tab:red", "idm-mobil": "tab:green"}
MARKERS = ("o", "s", "^", "D", "v", "P", "X", "*")


def subplots(*args, figsize: tuple[float, float], **kwargs):
    """A `Figure` and its axes, like pyplot's `subplots` without pyplot."""
    fig = Figure(figsize=figsize)
    return fig, fig.subplots(*args, **kwargs)


LABEL_SETTINGS = 3
"""At most this many parameter settings are written out in a row's label; more are summarised."""


def params_label(params: str) -> str:
    """A row's `params` JSON for a label: each key's last part and its value to 3 significant
    digits; beyond `LABEL_SETTINGS` keys, the first two, the number left out and a short digest
    that tells two settings apart (a tuned params file sets a dozen keys)."""
    import hashlib

    held = json.loads(params or "{}")
    items = [f"{key.rsplit('.', 1)[-1]}={value:.3g}" if isinstance(value, float)
             else f"{key.rsplit('.', 1)[-1]}={value}" for key, value in sorted(held.items())]
    if len(items) <= LABEL_SETTINGS:
        return ", ".join(items)
    digest = hashlib.sha1(params.encode()).hexdigest()[:6]
    return f"{', '.join(items[:2])} +{len(items) - 2} more [{digest}]"


def _label(s: dict) -> str:
    parts = [s["controller"], s["env"].replace("-v0", ""), f"d={s['density']:g}"]
    if s["params"] not in ("{}", ""):
        parts.append(params_label(s["params"]))
    return " ".join(parts)


def collision_and_speed(summary: list[dict]):
    """Collision rate (Wilson 95 %) and mean speed (t 95 %) per group, side by side."""
    fig, axes = subplots(1, 2, figsize=(11, 0.45 * len(summary) + 1.8), sharey=True)
    y = np.arange(len(summary))
    labels = [_label(s) for s in summary]
    colours = [COLOURS.get(s["controller"], "k") for s in summary]
    rate = np.array([s["collision_rate"] for s in summary]) * 100
    lo = np.maximum(rate - np.array([s["collision_ci_low"] for s in summary]) * 100, 0)
    hi = np.maximum(np.array([s["collision_ci_high"] for s in summary]) * 100 - rate, 0)
    axes[0].barh(y, rate, color=colours, xerr=[lo, hi], capsize=3)
    axes[0].set_xlabel("collision rate [%] (Wilson 95 %)")
    speed = np.array([s["mean_speed_mps"] for s in summary])
    s_lo = np.maximum(speed - np.array([s["mean_speed_ci_low"] for s in summary]), 0)
    s_hi = np.maximum(np.array([s["mean_speed_ci_high"] for s in summary]) - speed, 0)
    axes[1].barh(y, speed, color=colours, xerr=[s_lo, s_hi], capsize=3)
    axes[1].set_xlabel("mean forward speed [m/s] (95 %)")
    axes[1].set_xlim(max(0.0, speed.min() - 5), speed.max() + 2)
    axes[0].set_yticks(y, labels)
    axes[0].invert_yaxis()
    fig.tight_layout()
    return fig


def speed_vs_safety(summary: list[dict]):
    """Mean speed against collision rate, one point per group: colour by controller, marker by
    condition (env, density, params), named in a legend beside the axes (labels written at the
    points overlapped where groups lie close)."""
    fig, ax = subplots(figsize=(9.0, 4.5))
    markers = {}
    for s in summary:
        condition = (s["env"], s["density"], s["params"])
        marker = markers.setdefault(condition, MARKERS[len(markers) % len(MARKERS)])
        ax.errorbar(100 * s["collision_rate"], s["mean_speed_mps"],
                    xerr=[[max(100 * (s["collision_rate"] - s["collision_ci_low"]), 0)],
                          [max(100 * (s["collision_ci_high"] - s["collision_rate"]), 0)]],
                    yerr=[[max(s["mean_speed_mps"] - s["mean_speed_ci_low"], 0)],
                          [max(s["mean_speed_ci_high"] - s["mean_speed_mps"], 0)]],
                    fmt=marker, color=COLOURS.get(s["controller"], "k"), capsize=3,
                    label=_label(s))
    ax.set_xlabel("collision rate [%] (Wilson 95 %)")
    ax.set_ylabel("mean forward speed [m/s] (95 %)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="center left", bbox_to_anchor=(1.01, 0.5), frameon=False)
    fig.tight_layout()
    return fig


def sweep_figure(summary: list[dict], key: str):
    """Each metric against the swept parameter `key`, one line per (controller, env, density)."""
    metrics = [("collision_rate", "collision rate"), ("mean_speed_mps", "mean speed [m/s]"),
               ("min_ttc_s", "median min TTC [s]"), ("rms_jerk_mps3", "RMS jerk [m/s^3]"),
               ("lane_changes", "lane changes / episode")]
    fig, axes = subplots(1, len(metrics), figsize=(4 * len(metrics), 3.4))
    from apf_highway.params import default_value

    lines = defaultdict(list)
    for s in summary:  # a row at the default value stores no override for it
        value = json.loads(s["params"]).get(key, default_value(key))
        lines[(s["controller"], s["env"], s["density"])].append((float(value), s))
    for (controller, env, density), pts in sorted(lines.items()):
        pts.sort(key=lambda p: p[0])
        x = [p[0] for p in pts]
        for ax, (m, title) in zip(axes, metrics, strict=True):
            ax.plot(x, [p[1][m] for p in pts], "o-", color=COLOURS.get(controller),
                    label=f"{controller} {env} d={density:g}")
            ax.set_xlabel(key)
            ax.set_title(title, fontsize=9)
    axes[0].legend(fontsize=7)
    fig.tight_layout()
    return fig


def compare_figure(compared: list[dict], columns: int = 4):
    """Paired differences against the baseline with their 95 % intervals: one panel per metric
    (`columns` to a row), one line per (controller, condition); a dashed line at no
    difference."""
    metrics = list(dict.fromkeys(r["metric"] for r in compared))
    labels = list(dict.fromkeys(_label(r) for r in compared))
    cols = min(columns, len(metrics))
    rows = -(-len(metrics) // cols)
    fig, axes = subplots(rows, cols, figsize=(3.6 * cols, rows * (0.3 * len(labels) + 1.2)),
                         sharey=True, squeeze=False)
    y = {label: i for i, label in enumerate(labels)}
    for k, ax in enumerate(axes.flat):
        if k >= len(metrics):
            ax.set_visible(False)
            continue
        for r in (r for r in compared if r["metric"] == metrics[k]):
            ax.errorbar(r["mean_diff"], y[_label(r)],
                        xerr=[[r["mean_diff"] - r["ci_low"]], [r["ci_high"] - r["mean_diff"]]],
                        fmt="o", color=COLOURS.get(r["controller"], "k"), capsize=3)
        ax.axvline(0.0, color="k", lw=0.8, ls="--")
        ax.set_title(metrics[k], fontsize=8)
        ax.grid(alpha=0.3)
    for ax in axes[:, 0]:
        ax.set_yticks(range(len(labels)), labels, fontsize=7)
    axes[0, 0].invert_yaxis()
    fig.suptitle(f"difference to {compared[0]['baseline']} on the same seeds (95 % CI)",
                 fontsize=9)
    fig.tight_layout()
    return fig


def bench_figures(summary: list[dict], rows: list[dict], experiment=None,
                  compared: list[dict] | None = None) -> dict:
    """name.png -> Figure for a bench: intervals, scatter, paired differences, and one sweep
    plot per swept key."""
    figures = {"collision_speed.png": collision_and_speed(summary),
               "speed_vs_safety.png": speed_vs_safety(summary)}
    if compared:
        figures["compare.png"] = compare_figure(compared)
    for key in (experiment.sweep if experiment is not None else {}):
        figures[f"sweep_{key.replace('.', '_')}.png"] = sweep_figure(summary, key)
    return figures


def tune_figure(trials: list[dict], importances: dict[str, float]):
    """A tune's study: each trial's mean score with the best so far (failed trials marked at
    the bottom), and the parameters' importances (once known)."""
    fig, (ax, imp) = subplots(1, 2, figsize=(11, 4.0), width_ratios=(3, 2))
    done = [t for t in trials if t["state"] == "complete"]
    x = [t["trial"] for t in done]
    y = [t["score"] for t in done]
    ax.plot(x, y, "o", color="tab:red", label="trial")
    best = np.maximum.accumulate(y) if y else []
    ax.step(x, best, where="post", color="k", label="best so far")
    failed = [t["trial"] for t in trials if t["state"] == "fail"]
    if failed:
        ax.plot(failed, [min(y, default=0.0)] * len(failed), "x", color="tab:gray",
                label="failed")
    ax.set_xlabel("trial")
    ax.set_ylabel("mean driving score over the suite")
    ax.legend(loc="lower right")
    names = sorted(importances, key=importances.get)
    imp.barh(names, [importances[n] for n in names], color="tab:blue")
    imp.set_xlabel("importance (Optuna)")
    if not names:
        imp.text(0.5, 0.5, "needs two complete trials", ha="center", transform=imp.transAxes)
    fig.tight_layout()
    return fig
