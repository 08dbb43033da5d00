"""`apf-highway` command line: parses arguments and hands over to library functions.

Exit codes: 0 success, 2 bad input (one line on stderr, no traceback), 1 anything else.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
from pathlib import Path

from apf_highway import signals
from apf_highway.errors import RunError, UsageError


def check_out_dir(path: str):
    """`exports.check_out_dir` (imported when called: it brings numpy)."""
    from apf_highway.exports import check_out_dir

    return check_out_dir(path)


class _Parser(argparse.ArgumentParser):
    """argparse that reports bad arguments as one line (exit 2) instead of usage + error."""

    def error(self, message: str):  # noqa: D401 - argparse API
        raise UsageError(f"{self.prog}: {message}")


def _pairs(items: list[str] | None, flag: str, example: str) -> dict[str, str]:
    """`KEY=VALUE` items of a repeatable flag -> {key: value text}; an item without '=' or a key
    given twice is an error."""
    pairs: dict[str, str] = {}
    for item in items or []:
        key, sep, value = item.partition("=")
        if not sep:
            raise UsageError(f"{flag} {item!r} is not key=value (e.g. {example})")
        key = key.strip()
        if key in pairs:
            raise UsageError(f"{flag} {key} is given twice")
        pairs[key] = value.strip()
    return pairs


def _set_pairs(items: list[str] | None) -> dict[str, str]:
    """`--set` items with one value each, keys checked against the parameters."""
    from apf_highway.params import split_key

    pairs = _pairs(items, "--set", "field.kv=0.2")
    for key in pairs:
        split_key(key)
    return pairs


def _params_overrides(params_file: str | None, set_items: list[str] | None,
                      controller: str) -> dict:
    """The parameter values of `--params FILE` (or of a preset, the controller's own) with the
    `--set` items (one value each) on top."""
    from apf_highway.params import load_params_file
    from apf_highway.presets import is_preset, preset_values

    overrides = _set_pairs(set_items)
    if any("," in v for v in overrides.values()):
        raise UsageError("episode and video take one value per --set key; sweeps belong to "
                         "bench")
    if is_preset(params_file):
        return {**preset_values(params_file, controller), **overrides}
    return {**(load_params_file(params_file) if params_file else {}), **overrides}


def episode_spec(env: str, controller: str, seed: int, set_items: list[str] | None = None,
                 env_set_items: list[str] | None = None, density: float | None = None,
                 stock_sim: bool = False, params_file: str | None = None):
    """The `EpisodeSpec` a command line names: `--params FILE` values, `--set` items
    (`section.key=value`, one value each) on top, and `--env-set` items (highway-env config
    keys), every name and value checked (UsageError, one line). Used by `apf-highway episode`
    and the experiments' scripts."""
    from apf_highway.episode import EpisodeSpec
    from apf_highway.params import Params

    overrides = _params_overrides(params_file, set_items, controller)
    spec = EpisodeSpec(env, controller, seed, density, Params().with_overrides(overrides),
                       _env_pairs(env_set_items), stock_sim)
    _check_episode_names(spec)
    return spec


def episode_arguments(parser, env: str, seed: int | None, controllers: str) -> None:
    """The arguments of an episode-style script's command line, for `episode_spec`: --env
    (default `env`), --controller (focal-relative; `controllers` lists the valid ones in the
    help), --seed (default `seed`; none when None), --set and --env-set (each repeatable)."""
    parser.add_argument("--env", default=env)
    parser.add_argument("--controller", default="focal-relative", help=controllers)
    if seed is not None:
        parser.add_argument("--seed", type=int, default=seed)
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    parser.add_argument("--env-set", action="append", default=[], metavar="KEY=VALUE",
                        help="a highway-env config key (duration=25)")


def cmd_episode(args) -> int:
    from apf_highway.episode import run_episode

    spec = episode_spec(args.env, args.controller, args.seed, args.set, args.env_set,
                        args.density, args.stock_sim, args.params)
    if args.video:
        from apf_highway.video import check_video_path, record_episode

        check_video_path(Path(args.video))
        metrics, timing = record_episode(spec, Path(args.video), overlay=not args.no_overlay)
    else:
        metrics, timing = run_episode(spec), {}
    several = isinstance(metrics, list)  # a multi-ego env: one block per ego
    blocks = [{**m.to_dict(), **timing} for m in (metrics if several else [metrics])]
    head = {"env": spec.env, "controller": spec.controller, "seed": spec.seed,
            "density": spec.density,
            "params": _params_overrides(args.params, args.set, args.controller)}
    if args.json:
        body = {"egos": [_plain(b) for b in blocks]} if several else blocks[0]
        print(json.dumps(_plain({**head, **body}), allow_nan=False))
        return 0
    print(f"{spec.controller} on {spec.env}, seed {spec.seed}"
          + (f", density {spec.density:g}" if spec.density else ""))
    for ego, values in enumerate(blocks):
        if several:
            print(f" ego {ego}")
        for key, value in values.items():
            print(f"  {key:24s} {value:.3f}" if isinstance(value, float) else
                  f"  {key:24s} {value}")
    return 0


def _plain(values: dict) -> dict:
    """JSON-ready values: numpy scalars as Python ones, a non-finite number as null."""
    out = {}
    for key, value in values.items():
        value = value.item() if hasattr(value, "item") and not isinstance(value, dict) else value
        if isinstance(value, float) and not math.isfinite(value):
            value = None
        out[key] = value
    return out


def _check_episode_names(spec) -> None:
    from apf_highway.bench import MAX_SEED
    from apf_highway.driver import check_name
    from apf_highway.envs import check_env
    from apf_highway.highway import check_env_config

    check_name(spec.controller, (spec.env,))
    check_env(spec.env)
    if not 0 <= spec.seed <= MAX_SEED:
        raise UsageError(f"--seed {spec.seed} must be >= 0 and <= {MAX_SEED} (2**63 - 1)")
    check_env_config(spec.env, spec.env_config)


def cmd_bench(args) -> int:
    from apf_highway.bench import load_experiment, run_bench
    from apf_highway.params import load_params_file
    from apf_highway.presets import is_preset

    # the experiment file's [set], then the params file, then --set (a preset under them all)
    preset = args.params if is_preset(args.params) else None
    settings = {**(load_params_file(args.params) if args.params and not preset else {}),
                **(_sweep_pairs(args.set) or {})}
    flags = {"envs": args.env, "controllers": args.controllers, "seeds": args.seeds,
             "densities": args.density, "set": settings or None, "preset": preset,
             "env": _env_pairs(args.env_set) or None, "stock_sim": args.stock_sim or None}
    check_out_dir(args.out)
    exp, options = load_experiment(args.experiment, flags)
    workers = args.workers if args.workers is not None else options.get("workers")
    backend = args.backend or options.get("backend") or "local"
    result = run_bench(exp, Path(args.out), workers=workers, backend=backend,
                       ray_address=args.ray_address, force=args.force, quiet=args.quiet,
                       baseline=args.baseline or options.get("baseline"))
    print(f"{result['ran']} episodes run, {result['skipped']} already done, "
          f"{result['failed']} failed, {result['wall_s']:.1f} s; tables in {args.out}")
    if result["summary"] and not args.quiet:  # the short table; summary.md has every column
        from apf_highway.report import short_markdown

        print(short_markdown(result["summary"]), end="")
    if result["failed"]:
        print(f"apf-highway: {result['failed']} episodes failed; their errors are in "
              f"{Path(args.out) / 'failures.csv'}", file=sys.stderr)
        return 1
    return 0


def _env_pairs(items: list[str] | None) -> dict[str, str]:
    """`--env-set KEY=VALUE` items (checked against the env later, `check_env_config`)."""
    return _pairs(items, "--env-set", "lanes_count=3")


def _sweep_pairs(items: list[str] | None) -> dict[str, str] | None:
    """`--set KEY=V1[,V2...]` items of a bench, None when there are none."""
    return _pairs(items, "--set", "field.kv=0,0.2") or None


def cmd_tune(args) -> int:
    from apf_highway.presets import is_preset
    from apf_highway.tune import load_suite, run_tune

    if is_preset(args.params):
        raise UsageError(f"tune searches the values that --params {args.params} would hold "
                         "fixed; give tune a params FILE of values to hold, or none")
    check_out_dir(args.out)
    result = run_tune(load_suite(args.suite), args.controller, args.trials, Path(args.out),
                      base=_params_overrides(args.params, args.set, args.controller),
                      seed=args.seed,
                      workers=args.workers, backend=args.backend, ray_address=args.ray_address,
                      quiet=args.quiet)
    best = result["best"]
    print(f"{result['ran']} trials run, {result['finished']} finished in {args.out}"
          + (f"; best: trial {best[0]}, mean score {best[1]:.4f}; its values in "
             f"{result['params_file']} (--params)" if best else "; no complete trial"))
    return 0


def cmd_compare(args) -> int:
    from apf_highway.compare import COLUMNS, load_rows, paired_comparisons
    from apf_highway.driver import is_imported_name, known_names
    from apf_highway.exports import atomic_write_text, compare_markdown, csv_text

    if args.baseline not in known_names() and not is_imported_name(args.baseline):
        raise UsageError(f"unknown controller {args.baseline!r}; valid: "
                         f"{', '.join(known_names())}, or a pkg.module:attr that ran")
    out = check_out_dir(args.out) if args.out else None
    rows = load_rows(args.episodes)
    ran = sorted({r["controller"] for r in rows})
    if args.baseline not in ran:
        raise UsageError(f"--baseline {args.baseline!r} did not run in {args.episodes}; "
                         f"ran: {', '.join(ran)}")
    if len(ran) == 1:
        raise UsageError(f"only {ran[0]} ran in {args.episodes}; a comparison needs a second "
                         "controller")
    compared = paired_comparisons(rows, args.baseline)
    if not compared:
        raise UsageError(f"no controller in {args.episodes} ran the env, density, params and "
                         f"seeds that {args.baseline} ran; ran: {', '.join(ran)}")
    if out:
        out.mkdir(parents=True, exist_ok=True)
        atomic_write_text(out / "compare.csv", csv_text(compared, COLUMNS))
        atomic_write_text(out / "compare.md", compare_markdown(compared))
    print(compare_markdown(compared), end="")
    return 0


def cmd_report(args) -> int:
    from apf_highway import report

    if args.publish:
        files = [Path(f) for f in args.folders] or report.published_files(Path.cwd())
        for path in files:
            if not path.is_file():
                raise UsageError(f"--publish {str(path)!r} is not a Markdown file")
        changed = (report.stale_tables if args.check else report.publish)(files)
        for path, spec in changed:
            print(f"{path}: {'stale' if args.check else 'rewritten'}: {spec}")
        return 1 if args.check and changed else 0
    if not args.folders or not args.out:
        raise UsageError("report needs result folders and --out (or --publish [FILE ...])")
    videos = Path(args.videos) if args.videos else None
    for path in report.write_report([Path(f) for f in args.folders], Path(args.out), videos):
        print(path)
    return 0


def cmd_paper(args) -> int:
    from apf_highway.paper import run_paper

    out = run_paper(check_out_dir(args.out), Path(args.experiment) if args.experiment else None)
    print(out.read_text(), end="")
    return 0


def cmd_video(args) -> int:
    from apf_highway.episode import EpisodeSpec
    from apf_highway.params import Params
    from apf_highway.video import record_comparison

    out = check_out_dir(args.out)
    names = [c.strip() for c in args.controllers.split(",") if c.strip()]
    if not names:
        raise UsageError(f"--controllers {args.controllers!r} names no controller; e.g. "
                         "focal-relative,centred-ellipse")
    repeated = sorted({c for c in names if names.count(c) > 1})
    if repeated:
        raise UsageError(f"--controllers repeats {', '.join(repeated)}; each clip is one "
                         "controller's")
    env_config = _env_pairs(args.env_set)
    specs = [EpisodeSpec(args.env, c, args.seed, args.density, Params().with_overrides(
        _params_overrides(args.params, args.set, c)), env_config, args.stock_sim) for c in names]
    for spec in specs:
        _check_episode_names(spec)
    for path, note in record_comparison(specs, out, overlay=not args.no_overlay):
        print(f"{path}  ({note})")
    return 0


PARAMS_HELP = ("a TOML of parameter values with the keys of --set (following.a_max_mps2 = "
               "2.3), or 'tuned': each shape's packaged tuned values; over an experiment "
               "file's [set], under --set")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="apf-highway", description="APF controllers with relative-velocity "
                     "focal ellipses for highway-env: episodes, benchmarks, the paper's figures "
                     "and videos. Exit codes: 0 ok, 2 bad input, 1 other errors.")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    ep = sub.add_parser("episode", help="run one episode and print its metrics",
                        description="Run one highway-env episode with one controller.")
    ep.add_argument("--env", default="highway-fast-v0", help="default: highway-fast-v0")
    ep.add_argument("--controller", default="focal-relative",
                    help="circular, centred-ellipse, focal-obstacle, focal-relative, idm-mobil")
    ep.add_argument("--seed", type=int, default=1000, help="passed to env.reset(seed=...)")
    ep.add_argument("--density", type=float, help="vehicles_density (highway envs)")
    ep.add_argument("--params", metavar="FILE", help=PARAMS_HELP)
    ep.add_argument("--set", action="append", metavar="KEY=VALUE",
                    help="a parameter, e.g. field.kv=0.2 (repeatable; on top of --params)")
    ep.add_argument("--env-set", action="append", metavar="KEY=VALUE",
                    help="a highway-env config key, e.g. lanes_count=3 (repeatable)")
    ep.add_argument("--stock-sim", action="store_true",
                    help="highway-env's own road, not the faster one that gives the same results")
    ep.add_argument("--video", metavar="PATH", help="record to PATH (.mp4 or .gif)")
    ep.add_argument("--no-overlay", action="store_true", help="video without the field overlay")
    ep.add_argument("--json", action="store_true", help="one JSON object instead of a table")
    ep.set_defaults(func=cmd_episode)

    be = sub.add_parser("bench", help="run a benchmark or sweep into a resumable results store",
                        description="Run every episode of an experiment (file and/or flags) "
                                    "not yet in OUT/results.sqlite, then write tables and plots.")
    be.add_argument("experiment", nargs="?", help="experiment TOML file")
    be.add_argument("--env", action="append", help="env id (repeatable); overrides the file")
    be.add_argument("--controllers", help="comma list, e.g. focal-relative,idm-mobil")
    be.add_argument("--seeds", help="A:B (seeds A..B-1) or a,b,c")
    be.add_argument("--density", action="append", help="vehicles_density (repeatable)")
    be.add_argument("--params", metavar="FILE", help=PARAMS_HELP)
    be.add_argument("--set", action="append", metavar="KEY=V1[,V2...]",
                    help="parameter; several values sweep over them (grid over keys)")
    be.add_argument("--env-set", action="append", metavar="KEY=VALUE",
                    help="a highway-env config key, e.g. lanes_count=3 (repeatable)")
    be.add_argument("--stock-sim", action="store_true",
                    help="highway-env's own road, not the faster one that gives the same results")
    be.add_argument("--workers", type=int, help="local processes (default: number of cores)")
    be.add_argument("--backend", choices=("local", "ray"), help="default: local")
    be.add_argument("--ray-address", help="join this Ray cluster instead of a local instance")
    be.add_argument("--baseline", help="paired comparisons against this controller "
                    "(default: centred-ellipse when it ran)")
    be.add_argument("--force", action="store_true", help="add to an OUT of another experiment")
    be.add_argument("--quiet", action="store_true", help="no progress, no table")
    be.add_argument("--out", required=True, help="results folder (resumed when it exists)")
    be.set_defaults(func=cmd_bench)

    tu = sub.add_parser("tune", help="search a shape's parameters for the best driving score",
                        description="Optuna's TPE over a tuning suite (tuning seeds 0-999): "
                                    "trials until OUT/study.sqlite holds --trials finished ones "
                                    "(a rerun resumes), the best values in OUT/params.toml.")
    tu.add_argument("suite", nargs="?", help="suite TOML (default: the packaged tune_suite.toml)")
    tu.add_argument("--controller", required=True, help="the shape tuned, e.g. focal-relative")
    tu.add_argument("--trials", type=int, required=True, help="finished trials the study holds")
    tu.add_argument("--params", metavar="FILE", help=PARAMS_HELP + " (held fixed)")
    tu.add_argument("--set", action="append", metavar="KEY=VALUE",
                    help="a parameter held fixed (repeatable; on top of --params)")
    tu.add_argument("--seed", type=int, default=0, help="the sampler's seed (default 0)")
    tu.add_argument("--workers", type=int, help="local processes (default: number of cores)")
    tu.add_argument("--backend", choices=("local", "ray"), default="local")
    tu.add_argument("--ray-address", help="join this Ray cluster instead of a local instance")
    tu.add_argument("--quiet", action="store_true", help="no progress lines")
    tu.add_argument("--out", required=True, help="study folder (resumed when it exists)")
    tu.set_defaults(func=cmd_tune)

    co = sub.add_parser("compare", help="paired comparisons of stored episodes",
                        description="Each controller against a baseline on the seeds both ran "
                                    "(signed-rank, exact McNemar), from a bench folder or an "
                                    "episodes.csv.")
    co.add_argument("episodes", help="bench folder (results.sqlite) or episodes.csv")
    co.add_argument("--baseline", default="centred-ellipse", help="default: centred-ellipse")
    co.add_argument("--out", help="also write compare.csv and compare.md into this folder")
    co.set_defaults(func=cmd_compare)

    re_ = sub.add_parser("report", help="tables and plots of result folders: Markdown + HTML",
                         description="Write OUT/report.md and a self-contained OUT/report.html "
                                     "(tables, figures, links to clips) from the stored results "
                                     "of each folder (a bench --out or a folder with its "
                                     "episodes.csv); or, with --publish, rewrite the marked "
                                     "tables of Markdown files (default: README.md, "
                                     "docs/*.md and docs/*/README.md) from the folders "
                                     "they name.")
    re_.add_argument("folders", nargs="*", help="result folders (with --publish: Markdown files)")
    re_.add_argument("--out", help="report folder")
    re_.add_argument("--videos", default="videos", help="clips to link (default: videos)")
    re_.add_argument("--publish", action="store_true",
                     help="rewrite the marked tables of Markdown files from their stores")
    re_.add_argument("--check", action="store_true",
                     help="with --publish: rewrite nothing, list stale tables, exit 1 if any")
    re_.set_defaults(func=cmd_report)

    pa = sub.add_parser("paper", help="reproduce the paper's Figures 2-6 with metrics",
                        description="Run the point-robot scenarios of the paper (packaged; "
                                    "--experiment for your own file).")
    pa.add_argument("--experiment", help="scenario file (default: the packaged paper.toml)")
    pa.add_argument("--out", required=True)
    pa.set_defaults(func=cmd_paper)

    vi = sub.add_parser("video", help="record one seed with several controllers",
                        description="Record the same seed with each controller, plus a "
                                    "stacked comparison of the first two.")
    vi.add_argument("--env", default="highway-v0")
    vi.add_argument("--controllers", default="focal-relative,centred-ellipse")
    vi.add_argument("--seed", type=int, default=1000)
    vi.add_argument("--density", type=float)
    vi.add_argument("--params", metavar="FILE", help=PARAMS_HELP)
    vi.add_argument("--set", action="append", metavar="KEY=VALUE")
    vi.add_argument("--env-set", action="append", metavar="KEY=VALUE",
                    help="a highway-env config key, e.g. lanes_count=3 (repeatable)")
    vi.add_argument("--stock-sim", action="store_true",
                    help="highway-env's own road, not the faster one that gives the same results")
    vi.add_argument("--no-overlay", action="store_true")
    vi.add_argument("--out", required=True)
    vi.set_defaults(func=cmd_video)
    return parser


def _interrupted() -> int:
    print("apf-highway: interrupted; finished episodes are kept", file=sys.stderr)
    return 130


def main(argv: list[str] | None = None) -> int:
    """Run one command; SIGINT and SIGTERM stop it in any phase with exit 130 (`signals`), the
    episodes finished by then kept."""
    if not signals.installed():  # the console script installs it before importing this
        signals.install()
    try:
        signals.release()
        args = build_parser().parse_args(argv)
        return args.func(args)
    except UsageError as exc:
        print(f"apf-highway: error: {exc}", file=sys.stderr)
        return 2
    except RunError as exc:
        print(f"apf-highway: error: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        return _interrupted()
    except Exception as exc:  # noqa: BLE001 - one line, not a traceback
        if signals.interrupted():  # the interrupt, as the code it cut reported it
            return _interrupted()
        print(f"apf-highway: {type(exc).__name__}: {exc}", file=sys.stderr)
        if os.environ.get("APF_HIGHWAY_DEBUG"):
            raise
        return 1


def finish(code: int) -> int:
    """`code`, or, interrupted (130), the process ended at once (`os._exit`, streams flushed):
    the interpreter's own finalization can abort (SIGABRT) after an interrupt cut an extension
    module's import short. Both entry points end so (`console.main`, `python -m`)."""
    if code == 130:
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(130)
    return code


if __name__ == "__main__":
    sys.exit(finish(main()))
