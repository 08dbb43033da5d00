"""Reports from stored results: the tables of one or more result folders as Markdown, one
self-contained HTML page, and the published tables of the README and docs/ rewritten from the
stores they name.

A result folder is a bench's `--out` (its results.sqlite, read without writing) or a folder
holding the episodes.csv it wrote (docs/*/). Every table is computed from the episode rows
alone (`exports.summarise`, `compare.paired_comparisons`), so a published table can be checked
against a regeneration at any time (`stale_tables`).

Published tables sit between two comments in a Markdown file:

    <!-- report KIND FOLDER[+FOLDER...] [key=value ...] -->
    ...the table, written by `publish`...
    <!-- /report -->

KIND is `short` (collisions, at fault, speed, TTC, comfort, arrived where it applies: the table
`bench` prints), `full` (every summary column: summary.md's), `paired` (each controller
against `baseline=NAME`, default centred-ellipse), `twins` (each connected-lane twin against
its older id, `envs.twin_of`, driver by driver on the seeds both ran), `settings` (each
controller run with parameter settings against its own default rows, paired), `tuned` (each
controller at its one parameter setting against `baseline=NAME` at its own, paired: shapes
compared each with its tuned values), `ranking` (the same, one line an env: each controller's
mean score and `baseline=NAME`'s paired lead over it), `include` (FOLDER is
a Markdown table file another command wrote, e.g. `apf-highway paper`'s paper_metrics.md,
copied as it is) or `tune` (each FOLDER an `apf-highway tune --out`: its trials.csv, the
defaults against the best trial, `tune.studies_markdown`); keys filter the rows: `env=`,
`density=`, `controller=` (comma lists) and `params=` (`{}`: the defaults), `ego=` (one car of
a multi-ego env); `metrics=` (comma list) the paired table's metrics; `shared=` (comma list
of parameter keys) the parameters that a setting's rows and the defaults' rows they are paired
with share, like the env config (`settings`, `tuned`, `ranking`: a table run before a default
changed, `"routes.commit": false`, beside the defaults' rows of that time). FOLDER is relative
to the repository root (docs/'s parent for files in docs/ and its folders).
"""

from __future__ import annotations

import base64
import html
import re
from pathlib import Path

from apf_highway.compare import (
    CONTINUOUS,
    DEFAULT_BASELINE,
    EVENTS,
    compared_metric,
    load_rows,
    paired_comparisons,
)
from apf_highway.errors import UsageError
from apf_highway.exports import (
    FLAGS,
    atomic_write_text,
    markdown_table,
    summarise,
    summary_markdown,
)
from apf_highway.metrics import applies

KINDS = ("short", "full", "paired", "twins", "settings", "tuned", "ranking", "include", "tune")
MARKER = re.compile(r"<!-- report (?P<spec>[^>]*?) -->\n(?P<body>.*?)<!-- /report -->", re.S)
FILTERS = ("env", "density", "controller", "params", "baseline", "metrics", "ego", "shared")
FIGURES = ("collision_speed.png", "speed_vs_safety.png", "compare.png")


def folder_rows(folder: Path) -> list[dict]:
    """The episode rows of a result folder with numbers as numbers (an episodes.csv holds
    text); UsageError when it holds none."""
    folder = Path(folder)
    stored = folder / "results.sqlite"
    rows = load_rows(folder if stored.is_file() or not (folder / "episodes.csv").is_file()
                     else folder / "episodes.csv")
    text = {"controller", "env", "params", "status", "error"}
    out = []
    for r in rows:
        row = {}
        for key, value in r.items():
            if key in text or value in (None, ""):
                row[key] = value if value is not None else ""
            else:
                row[key] = float(value)
        for flag in FLAGS:
            if flag in row and row[flag] != "":
                row[flag] = int(bool(row[flag]))
        row["seed"] = int(row["seed"])
        row["params"] = row["params"] or "{}"
        out.append(row)
    return out


def select(rows: list[dict], filters: dict[str, str]) -> list[dict]:
    """The rows that pass `filters` (env, density, controller: comma lists; params: exact;
    ego: one ego of a multi-ego env, 0 on every other)."""
    keep = rows
    if "env" in filters:
        keep = [r for r in keep if r["env"] in filters["env"].split(",")]
    if "controller" in filters:
        keep = [r for r in keep if r["controller"] in filters["controller"].split(",")]
    if "density" in filters:
        wanted = {float(d) for d in filters["density"].split(",")}
        keep = [r for r in keep if float(r["density"]) in wanted]
    if "params" in filters:
        keep = [r for r in keep if r["params"] == filters["params"]]
    if "ego" in filters:
        keep = [r for r in keep if int(r.get("ego") or 0) == int(filters["ego"])]
    return keep


def _pct(rate: float, low: float, high: float) -> str:
    return f"{100 * rate:.1f} % [{100 * low:.1f}, {100 * high:.1f}]"


def short_markdown(summary: list[dict]) -> str:
    """The short table: the driving score (mean, t 95 %), collisions and at fault (Wilson
    95 %), mean speed (t 95 %), median minimum TTC, nuPlan-comfortable share; `arrived` only
    where an env of the table has a destination, `overtook` and head-on collisions only where
    one has an oncoming lane (a dash on the rows of the envs they do not apply to); params only
    where the rows' differ."""
    envs = {s["env"] for s in summary}
    optional = [(name, title) for name, title in (
        ("arrived", "arrived"), ("overtook", "overtook"), ("head_on", "head-on"))
        if any(applies({"head_on": "crashed_head_on"}.get(name, name), e) for e in envs)]
    with_params = len({s["params"] for s in summary}) > 1
    header = ["controller", "env", "density", *(["params"] if with_params else []), "episodes",
              "score [95 % CI]", "collisions [95 % CI]", "at fault", "mean speed m/s [95 % CI]",
              "median min TTC s", "comfortable", *(title for _, title in optional)]
    rows = []
    for s in summary:
        cells = [s["controller"], s["env"], f"{s['density']:g}",
                 *([s["params"]] if with_params else []), str(s["episodes"]),
                 score_cell(s),
                 _pct(s["collision_rate"], s["collision_ci_low"], s["collision_ci_high"]),
                 f"{100 * s['at_fault_rate']:.0f} %",
                 f"{s['mean_speed_mps']:.2f} [{s['mean_speed_ci_low']:.2f}, "
                 f"{s['mean_speed_ci_high']:.2f}]",
                 f"{s['min_ttc_s']:.2f}", f"{100 * s['comfortable_rate']:.0f} %"]
        for name, _ in optional:
            rate = s[f"{name}_rate"]
            cells.append("–" if rate == "" else f"{100 * rate:.0f} %")
        rows.append(cells)
    return markdown_table(header, rows)


def score_cell(s: dict, key: str = "score") -> str:
    """A summary row's mean score with its 95 % interval; "not stored" for episodes recorded
    before the score existed."""
    if s[key] != s[key]:  # NaN
        return "not stored"
    return f"{s[key]:.3f} [{s[key + '_ci_low']:.3f}, {s[key + '_ci_high']:.3f}]"


PAIRED_METRICS = ("score", "crashed", "crashed_at_fault", "mean_speed_mps", "arrived",
                  "comfortable", "min_ttc_s")
"""The paired table's metrics unless `metrics=` names others."""


def difference_cell(r: dict) -> str:
    """A paired comparison's cell: the mean difference with its 95 % interval and p (events in
    percentage points)."""
    scale, unit = (100, " %") if r["test"] == "exact McNemar" else (1, "")
    return (f"{scale * r['mean_diff']:+.2f}{unit} [{scale * r['ci_low']:+.2f}, "
            f"{scale * r['ci_high']:+.2f}], p = {r['p_value']:.2g}")


def paired_markdown(compared: list[dict], metrics: tuple[str, ...] = PAIRED_METRICS) -> str:
    """Each controller against the baseline, one row per (controller, env, density, params),
    one column per metric: the mean difference with its 95 % interval and p (and, for events,
    the discordant seeds: only the controller / only the baseline)."""
    present = [m for m in metrics if any(r["metric"] == m for r in compared)]
    groups: dict[tuple, dict[str, dict]] = {}
    for r in compared:
        key = (r["controller"], r["env"], r["density"], r["params"])
        groups.setdefault(key, {})[r["metric"]] = r
    with_params = len({k[3] for k in groups}) > 1
    header = ["controller", "baseline", "env", "density", *(["params"] if with_params else []),
              "n", *present]
    rows = []
    for (controller, env, density, params), by_metric in groups.items():
        first = next(iter(by_metric.values()))
        cells = [controller, first["baseline"], env, f"{density:g}",
                 *([params] if with_params else []), str(first["n"])]
        for m in present:
            r = by_metric.get(m)
            if r is None:
                cells.append("–")
                continue
            cell = difference_cell(r)
            if r["only_controller"] != "":
                cell += f" ({r['only_controller']} / {r['only_baseline']})"
            cells.append(cell)
        rows.append(cells)
    return markdown_table(header, rows) if rows else ""


TWIN_METRICS = ("score", "crashed", "crashed_at_fault", "arrived", "mean_speed_mps")
"""The twins table's metrics."""
SAME_EPISODE = ("crashed", "distance_m", "mean_speed_mps", "min_gap_m", "rms_jerk_mps3")
"""Columns that two episodes share when their traffic did not part (the twins table's "same
episode" count)."""


def twins_markdown(rows: list[dict]) -> str:
    """Each connected-lane twin in `rows` against its older id (`envs.twin_of`) in them, for
    each driver, density and params both ran, on the seeds both ran: how many episodes came
    out the same (`SAME_EPISODE`: the traffic never parted), and the paired difference (twin -
    older) of each of `TWIN_METRICS` that applies and is stored, as in the paired table."""
    from apf_highway import envs

    by_key: dict[tuple, dict[int, dict]] = {}
    for r in rows:
        by_key.setdefault((r["env"], r["controller"], float(r["density"]), r["params"]),
                          {})[(int(r["seed"]), int(r.get("ego") or 0))] = r
    out, params_seen = [], set()
    for (env, controller, density, params), episodes in sorted(by_key.items()):
        older = envs.twin_of(env) if env in envs.highway_env_ids() else None
        base = by_key.get((older, controller, density, params))
        if base is None:
            continue
        seeds = sorted(set(episodes) & set(base))
        if not seeds:
            continue
        pairs = [(episodes[s], base[s]) for s in seeds]
        same = sum(all(a.get(k) == b.get(k) for k in SAME_EPISODE) for a, b in pairs)
        params_seen.add(params)
        cells = [controller, env, older, f"{density:g}", params, str(len(seeds)), str(same)]
        for metric in TWIN_METRICS:
            if not applies(metric, env) or not all(
                    a.get(metric) not in (None, "") and b.get(metric) not in (None, "")
                    for a, b in pairs):
                cells.append("–")
                continue
            cells.append(difference_cell(compared_metric(metric, pairs)))
        out.append(cells)
    if not out:
        raise UsageError("no connected-lane twin and its older id ran the same driver here")
    with_params = len(params_seen) > 1
    header = ["controller", "twin", "older id", "density", *(["params"] if with_params else []),
              "n", "same episode", *TWIN_METRICS]
    return markdown_table(header, [c if with_params else c[:4] + c[5:] for c in out])


def split_params(params: str, shared: tuple[str, ...] = ()) -> tuple[str, str]:
    """A row's params as JSON (env config `env.*` and simulator `sim.*` keys and the `shared`
    parameter keys, the parameter settings): what a run's episodes share whatever their
    settings, and the settings."""
    import json

    from apf_highway.store import canonical_params

    held = json.loads(params or "{}")
    env = {k: v for k, v in held.items() if k.startswith(("env.", "sim.")) or k in shared}
    return canonical_params(env), canonical_params({k: held[k] for k in held.keys() - env})


def by_setting(rows: list[dict], kind: str, shared: tuple[str, ...] = ()
               ) -> dict[str, tuple[list[dict], list[dict]]]:
    """Each controller's rows split into (with its parameter setting, with the defaults), the
    params of both cut to the env config and the `shared` keys (`split_params`); one setting
    per controller."""
    split = {}
    for name in sorted({r["controller"] for r in rows}):
        mine = [r for r in rows if r["controller"] == name]
        parts = [split_params(r["params"], shared) for r in mine]
        settings = {setting for _, setting in parts} - {"{}"}
        if len(settings) > 1:
            raise UsageError(f"{name} ran with {len(settings)} parameter settings here; the "
                             f"{kind} table takes one a controller")
        relabelled = [({**r, "params": env}, setting != "{}")
                      for r, (env, setting) in zip(mine, parts, strict=True)]
        split[name] = ([r for r, own in relabelled if own],
                       [r for r, own in relabelled if not own])
    return split


def settings_markdown(rows: list[dict], metrics: tuple[str, ...] = PAIRED_METRICS,
                      shared: tuple[str, ...] = ()) -> str:
    """Each controller run with parameter settings (params beyond the env's and `shared`)
    against its own rows with the defaults, on the same env, env config, shared keys, density
    and seed (e.g. a tuned params.toml against the defaults), as the paired table; one setting
    per controller."""
    compared = []
    for own, defaults in by_setting(rows, "settings", shared).values():
        compared += paired_comparisons(
            own + [{**r, "controller": "defaults"} for r in defaults], baseline="defaults")
    if not compared:
        raise UsageError("no controller ran both with settings and with the defaults here")
    return paired_markdown(compared, metrics)


def tuned_markdown(rows: list[dict], baseline: str,
                   metrics: tuple[str, ...] = PAIRED_METRICS, shared: tuple[str, ...] = ()
                   ) -> str:
    """Each controller at its own parameter setting (e.g. its shape's tuned params.toml)
    against the baseline at its own, on the same env, env config, density and seed, as the
    paired table: shapes compared each as tuned. One setting per controller."""
    own = [r for mine, _ in by_setting(rows, "tuned", shared).values() for r in mine]
    if baseline not in {r["controller"] for r in own}:
        raise UsageError(f"the baseline {baseline} ran with no parameter setting here")
    compared = paired_comparisons(own, baseline=baseline)
    if not compared:
        raise UsageError(f"no controller shares a seed with {baseline} here")
    return paired_markdown(compared, metrics)


def ranking_markdown(rows: list[dict], reference: str, metric: str = "score",
                     shared: tuple[str, ...] = ()) -> str:
    """One line per env, env config and density: each controller's mean `metric` at its one
    parameter setting and, beside each other controller's, the reference's paired lead over
    it (mean difference on the seeds both ran; signed-rank p, McNemar's for an event such as
    `crashed`), envs where the metric applies: shapes ranked each as tuned."""
    import json
    from collections import defaultdict

    own = [r for mine, _ in by_setting(rows, "ranking", shared).values() for r in mine
           if r.get(metric) not in (None, "") and applies(metric, r["env"])]
    others = sorted({r["controller"] for r in own} - {reference})
    if reference not in {r["controller"] for r in own}:
        raise UsageError(f"the reference {reference} ran with no parameter setting here")
    groups: dict[tuple, dict[str, dict]] = defaultdict(lambda: defaultdict(dict))
    for r in own:
        groups[(r["env"], r["params"], float(r["density"]))][r["controller"]][
            (int(r["seed"]), int(r.get("ego") or 0))] = r

    def mean(episodes: dict) -> float:
        return sum(float(r[metric]) for r in episodes.values()) / len(episodes)

    lines = []
    for (env, params, density), by in sorted(groups.items()):
        ref = by.get(reference)
        if not ref:
            continue
        config = ", ".join(f"{k.removeprefix('env.')} {v}"
                           for k, v in json.loads(params).items())
        cells = [env + (f" ({config})" if config else ""), f"{density:g}", str(len(ref)),
                 f"{mean(ref):.3f}"]
        for name in others:
            seeds = sorted(set(by.get(name, {})) & set(ref))
            if not seeds:
                cells.append("–")
                continue
            lead = compared_metric(metric, [(ref[s], by[name][s]) for s in seeds])
            cells.append(f"{mean(by[name]):.3f} ({lead['mean_diff']:+.3f}, "
                         f"p = {lead['p_value']:.2g})")
        lines.append(cells)
    if not lines:
        raise UsageError(f"{reference} shares no env with another controller here")
    return markdown_table(["env", "density", "n", f"{reference} {metric}",
                           *(f"{name} ({reference}'s lead, p)" for name in others)], lines)


def table(kind: str, rows: list[dict], filters: dict[str, str] | None = None) -> str:
    """One table of `KINDS` from episode rows, after `select`."""
    filters = filters or {}
    rows = select(rows, filters)
    if not rows:
        raise UsageError(f"no episode rows pass {filters or 'no filter'}")
    if kind == "short":
        return short_markdown(summarise(rows))
    if kind == "full":
        return summary_markdown(summarise(rows))
    if kind == "twins":
        return twins_markdown(rows)
    metrics = tuple(filters["metrics"].split(",")) if "metrics" in filters else PAIRED_METRICS
    unknown = [m for m in metrics if m not in CONTINUOUS + EVENTS]
    if unknown:  # one that does not apply to these envs is left out; a misspelt one is refused
        raise UsageError(f"metrics={','.join(unknown)}: no such paired metric; valid: "
                         f"{', '.join(CONTINUOUS + EVENTS)}")
    baseline = filters.get("baseline", DEFAULT_BASELINE)
    shared = tuple(filters["shared"].split(",")) if "shared" in filters else ()
    if shared:
        from apf_highway.params import default_value

        for key in shared:
            default_value(key)  # UsageError for a key that is no parameter
    if kind == "settings":
        return settings_markdown(rows, metrics, shared)
    if kind == "tuned":
        return tuned_markdown(rows, baseline, metrics, shared)
    if kind == "ranking":
        return ranking_markdown(rows, baseline, metrics[0] if "metrics" in filters else "score",
                                shared)
    if kind == "paired":
        return paired_markdown(paired_comparisons(rows, baseline), metrics)
    raise UsageError(f"unknown table kind {kind!r}; valid: {', '.join(KINDS)}")


def parse_spec(spec: str) -> tuple[str, list[str], dict[str, str]]:
    """A marker's `KIND FOLDER[+FOLDER...] key=value ...` -> (kind, folders, filters)."""
    words = spec.split()
    if len(words) < 2 or words[0] not in KINDS:
        raise UsageError(f"report marker {spec!r} is not 'KIND FOLDER [key=value ...]' with "
                         f"KIND one of {', '.join(KINDS)}")
    filters = {}
    for word in words[2:]:
        key, sep, value = word.partition("=")
        if not sep or key not in FILTERS:
            raise UsageError(f"report marker {spec!r}: {word!r} is not one of "
                             f"{', '.join(f + '=...' for f in FILTERS)}")
        filters[key] = value
    return words[0], words[1].split("+"), filters


def _root_of(path: Path) -> Path:
    """The folder a file's markers name folders from: the repository root (the parent of docs/,
    for a file in docs/ or in one of its folders)."""
    folder = path.resolve().parent
    for candidate in (folder, folder.parent):
        if candidate.name == "docs":
            return candidate.parent
    return folder


def regenerate(path: Path) -> tuple[str, list[str]]:
    """(the text of the Markdown file `path` with every marked table regenerated, the specs
    of the tables that changed)."""
    path = Path(path)
    text = path.read_text()
    root = _root_of(path)
    cache: dict[str, list[dict]] = {}
    changed = []

    def fill(match: re.Match) -> str:
        kind, folders, filters = parse_spec(match["spec"])
        if kind in ("include", "tune"):
            from apf_highway.tune import studies_markdown

            body = ((root / folders[0]).read_text() if kind == "include"
                    else studies_markdown([root / f for f in folders]))
            if body != match["body"]:
                changed.append(match["spec"])
            return f"<!-- report {match['spec']} -->\n{body}<!-- /report -->"
        rows = []
        for folder in folders:
            if folder not in cache:
                cache[folder] = folder_rows(root / folder)
            rows += cache[folder]
        try:
            body = table(kind, rows, filters)
        except UsageError as exc:
            raise UsageError(f"{path}: <!-- report {match['spec']} -->: {exc}") from None
        if body != match["body"]:
            changed.append(match["spec"])
        return f"<!-- report {match['spec']} -->\n{body}<!-- /report -->"

    return MARKER.sub(fill, text), changed


def publish(paths: list[Path]) -> list[tuple[Path, str]]:
    """Rewrite the marked tables of each Markdown file from their stores; returns the (file,
    spec) of every table that changed."""
    changed = []
    for path in paths:
        text, specs = regenerate(path)
        if specs:
            atomic_write_text(Path(path), text)
        changed += [(Path(path), spec) for spec in specs]
    return changed


def stale_tables(paths: list[Path]) -> list[tuple[Path, str]]:
    """The (file, spec) of every marked table that differs from its regeneration."""
    return [(Path(p), spec) for p in paths for spec in regenerate(Path(p))[1]]


# --- the report of result folders --------------------------------------------------------------
def folder_section(folder: Path, rows: list[dict]) -> tuple[str, list[Path]]:
    """One folder's Markdown section (its description where the experiment file names one,
    the short table, the paired tables against centred-ellipse and idm-mobil where they ran)
    and the figures it holds."""
    lines = [f"## {folder.name}", "", f"`{folder}`: {len(rows)} episodes, seeds "
             f"{min(r['seed'] for r in rows)}-{max(r['seed'] for r in rows)}.", "",
             table("short", rows)]
    controllers = {r["controller"] for r in rows}
    for baseline in (DEFAULT_BASELINE, "idm-mobil"):
        if baseline in controllers and len(controllers) > 1:
            paired = table("paired", rows, {"baseline": baseline})
            if paired:
                lines += ["", f"Paired against {baseline} (same seeds):", "", paired]
    figures = [folder / name for name in FIGURES if (folder / name).is_file()]
    figures += sorted(folder.glob("sweep_*.png"))
    return "\n".join(lines), figures


def clips_for(rows: list[dict], videos: Path | None) -> list[Path]:
    """The clips in `videos` of the envs the rows ran (file names starting with the env id)."""
    if videos is None or not videos.is_dir():
        return []
    envs = {r["env"] for r in rows}
    return sorted(p for p in videos.iterdir() if p.suffix in (".mp4", ".gif")
                  and any(p.name.startswith(env + "_") for env in envs))


def write_report(folders: list[Path], out: Path, videos: Path | None = None) -> tuple[Path, Path]:
    """OUT/report.md and OUT/report.html (tables, the folders' figures embedded, links to
    their clips in `videos`) of the result folders, from their stores alone."""
    from apf_highway.exports import check_out_dir

    out = check_out_dir(out)
    sections, pages = [], []
    for folder in folders:
        folder = Path(folder)
        rows = folder_rows(folder)
        text, figures = folder_section(folder, rows)
        clips = clips_for(rows, videos)
        md = text
        if figures:
            md += "\n\n" + "\n".join(f"![{f.name}]({_relative(f, out)})" for f in figures)
        if clips:
            md += "\n\nClips: " + ", ".join(f"[{c.name}]({_relative(c, out)})" for c in clips)
        sections.append(md)
        pages.append((text, figures, clips))
    out.mkdir(parents=True, exist_ok=True)
    md_path, html_path = out / "report.md", out / "report.html"
    atomic_write_text(md_path, "# Results report\n\n" + "\n\n".join(sections) + "\n")
    atomic_write_text(html_path, report_html(pages, out))
    return md_path, html_path


def _relative(path: Path, out: Path) -> str:
    import os

    return os.path.relpath(path.resolve(), out.resolve())


STYLE = """body{font-family:sans-serif;margin:2em;max-width:90em}
table{border-collapse:collapse;margin:1em 0;font-size:0.85em}
th,td{border:1px solid #bbb;padding:0.25em 0.6em;text-align:left}th{background:#eee}
img{max-width:100%;display:block;margin:1em 0}"""


def report_html(pages: list[tuple[str, list[Path], list[Path]]], out: Path) -> str:
    """One self-contained page: every section's Markdown (headings, paragraphs, tables) as
    HTML, its figures embedded as data URIs, links to its clips."""
    body = ["<h1>Results report</h1>"]
    for text, figures, clips in pages:
        body.append(markdown_html(text))
        for figure in figures:
            data = base64.b64encode(figure.read_bytes()).decode("ascii")
            body.append(f'<img alt="{html.escape(figure.name)}" '
                        f'src="data:image/png;base64,{data}">')
        if clips:
            links = ", ".join(f'<a href="{html.escape(_relative(c, out))}">'
                              f"{html.escape(c.name)}</a>" for c in clips)
            body.append(f"<p>Clips: {links}</p>")
    return ("<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">"
            f"<title>apf-highway results</title><style>{STYLE}</style></head>\n<body>\n"
            + "\n".join(body) + "\n</body></html>\n")


def markdown_html(text: str) -> str:
    """The Markdown this module writes (## headings, paragraphs, pipe tables, `code`) as
    HTML."""
    out, table_rows = [], []

    def inline(s: str) -> str:
        return re.sub(r"`([^`]*)`", r"<code>\1</code>", html.escape(s))

    def flush() -> None:
        if not table_rows:
            return
        head, *rest = table_rows
        out.append("<table><thead><tr>" + "".join(f"<th>{inline(c)}</th>" for c in head)
                   + "</tr></thead><tbody>" + "".join(
                       "<tr>" + "".join(f"<td>{inline(c)}</td>" for c in row) + "</tr>"
                       for row in rest) + "</tbody></table>")
        table_rows.clear()

    for line in text.splitlines():
        if line.startswith("|"):
            cells = [c.strip() for c in line.strip().strip("|").split("|")]
            if not all(set(c) <= {"-", ":"} and c for c in cells):
                table_rows.append(cells)
            continue
        flush()
        if line.startswith("## "):
            out.append(f"<h2>{inline(line[3:])}</h2>")
        elif line.strip():
            out.append(f"<p>{inline(line)}</p>")
    flush()
    return "\n".join(out)


def published_files(root: Path) -> list[Path]:
    """The Markdown files whose tables are published from stores: README.md, docs/*.md and the
    README.md of each results folder of docs/."""
    return [p for p in [root / "README.md", *sorted((root / "docs").glob("*.md")),
                        *sorted((root / "docs").glob("*/README.md"))] if p.is_file()]

