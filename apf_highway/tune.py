"""`apf-highway tune`: a shape's parameters searched with Optuna's TPE for the best mean driving
score over a tuning suite: the mean of its conditions' (env and density) mean scores, so each
condition weighs the same however many seeds it runs.

A suite is a TOML of `[[part]]` experiments (envs, seeds, densities, `[part.env]`) on tuning
seeds only (0-999), with an optional `[space]` of search ranges (default: the ranges declared
beside the parameters in `params`, each shape on its own sizes). The study lives in
`DIR/study.sqlite` and the episodes in `DIR/results.sqlite`: a rerun continues the study, and
a trial cut short (Ctrl-C, kill -9) is finished with its own parameters and the episodes it had
already run, so no trial is lost or repeated. The sampler is reseeded from `--seed` and the
trial's number before each trial, so an interrupted tune asks the same trials as one that
ran through. Trial 0 is the defaults; with `no_more_collisions` a trial with more collisions
than trial 0 is not feasible (Optuna's constrained TPE), and the best trial is the best
feasible one; a study scored under an earlier objective is not extended
(`check_objective`). After each trial: `trials.csv`, `params.toml` (the best
trial's values, for `--params`), `tune.md` and `trials.png`.
"""

from __future__ import annotations

import contextlib
import csv
import json
import math
import sys
import time
from dataclasses import dataclass, replace
from pathlib import Path

from apf_highway import signals
from apf_highway.bench import (
    Experiment,
    NullStream,
    Progress,
    check_experiment_keys,
    check_run_options,
    experiment_from_data,
    run_into_store,
)
from apf_highway.errors import RunError, UsageError
from apf_highway.params import (
    SearchRange,
    check_search_range,
    default_value,
    differing_overrides,
    search_space,
    split_key,
)
from apf_highway.store import KEY_COLUMNS, ResultsStore
from apf_highway.tomlfile import read_toml

SUITE_KEYS = ("description", "part", "space", "no_more_collisions")
PART_KEYS = ("envs", "seeds", "densities", "env", "description")
TUNING_SEEDS = range(0, 1000)
"""Seeds a suite may use; 1000 and above are the evaluation seeds, never tuned on."""
DEFAULT_SUITE = "tune_suite.toml"
"""The packaged suite (`apf_highway/scenarios/`), used when no suite file is given."""
STUDY_NAME = "apf-highway-tune"
TRIAL_COLUMNS = ("controller", "trial", "state", "score", "episodes", "collisions", "at_fault",
                 "arrived", "wall_s", "feasible", "asked")
"""trials.csv's first columns (`asked`: the largest --trials a run of the tune asked); then the
mean score of each suite condition, then each searched parameter."""


@dataclass(frozen=True)
class Suite:
    """What each trial runs: experiments without controllers (the tuned one is filled in), and
    the search space when the suite declares one (else the parameters' own ranges)."""

    parts: tuple[Experiment, ...]
    space: dict[str, SearchRange] | None = None
    description: str = ""
    name: str = DEFAULT_SUITE
    no_more_collisions: bool = False
    """A trial is feasible only with no more collisions (of any kind) than trial 0, the
    defaults; the best trial is the best feasible one (Optuna's constrained TPE)."""

    def fingerprint(self) -> str:
        """What makes two suites the same: every part's experiment (without its seeds' order),
        the declared space and the constraint."""
        return json.dumps({"parts": [[p.fingerprint(), sorted(p.seeds)] for p in self.parts],
                           "space": _space_json(self.space),
                           **({"no_more_collisions": True} if self.no_more_collisions else {})},
                          sort_keys=True)


def _space_json(space: dict[str, SearchRange] | None):
    return None if space is None else {k: [r.low, r.high, r.log] for k, r in space.items()}


def load_suite(path: str | Path | None) -> Suite:
    """The suite of a TOML file (None: the packaged default); UsageError, one line, for an
    unreadable file, an unknown key, a seed outside 0-999, or a bad search range."""
    if path is None:
        from importlib import resources

        with resources.as_file(resources.files("apf_highway").joinpath(
                "scenarios", DEFAULT_SUITE)) as packaged:
            return replace(load_suite(packaged), name=DEFAULT_SUITE)
    data = read_toml(path, "tuning suite")
    check_experiment_keys(data, str(path), SUITE_KEYS)
    parts_data = data.get("part")
    if not isinstance(parts_data, list) or not parts_data or not all(
            isinstance(p, dict) for p in parts_data):
        raise UsageError(f"{path}: a suite needs at least one [[part]] table (envs, seeds, "
                         "densities, [part.env])")
    parts = []
    for k, part in enumerate(parts_data):
        where = f"{path}: part {k + 1}"
        check_experiment_keys(part, where, PART_KEYS)
        for key in ("envs", "seeds"):
            if key not in part:
                raise UsageError(f"{where} names no {key}")
        # checked as an experiment of one shape; each trial puts the tuned one in its place
        exp, _ = experiment_from_data({**part, "controllers": ["focal-relative"]}, str(path), {})
        outside = [s for s in exp.seeds if s not in TUNING_SEEDS]
        if outside:
            raise UsageError(f"{where}: seed {outside[0]} is not a tuning seed; a suite uses "
                             "seeds 0-999 (1000-1099 are the evaluation seeds)")
        parts.append(replace(exp, controllers=()))
    space = _read_space(data["space"], path) if "space" in data else None
    constrained = data.get("no_more_collisions", False)
    if not isinstance(constrained, bool):
        raise UsageError(f"{path}: no_more_collisions = {constrained!r} must be true or false")
    return Suite(tuple(parts), space, str(data.get("description", "")), Path(path).name,
                 constrained)


def _read_space(table, path) -> dict[str, SearchRange]:
    """`[space]`: `"section.key" = [low, high]` or `[low, high, "log"]`."""
    if not isinstance(table, dict) or not table:
        raise UsageError(f"{path}: [space] must be a table of \"section.key\" = [low, high] "
                         '(or [low, high, "log"])')
    space = {}
    for dotted, value in table.items():
        split_key(dotted)
        if not isinstance(value, list) or len(value) not in (2, 3) or (
                len(value) == 3 and value[2] != "log"):
            raise UsageError(f"{path}: space {dotted} = {value!r} must be [low, high] or "
                             '[low, high, "log"]')
        space[dotted] = check_search_range(dotted, value[0], value[1], len(value) == 3)
    return space


def check_controller(name: str) -> None:
    """Only the field shapes are tuned (IDM + MOBIL and learned drivers have no parameters
    here)."""
    from apf_highway.fields import SHAPES

    if name not in SHAPES:
        raise UsageError(f"tune --controller {name!r}: only a field shape is tuned; valid: "
                         f"{', '.join(SHAPES)}")


def trial_specs(suite: Suite, controller: str, values: dict) -> list:
    """(store key, `EpisodeSpec`) of every episode of one trial with parameter `values`."""
    return [item for part in suite.parts
            for item in replace(part, controllers=(controller,), fixed=dict(values)).specs()]


@dataclass
class TrialResult:
    """One trial's episodes, summed up: `score` the mean of the conditions' mean scores (each
    over its episodes and egos)."""

    score: float
    episodes: int
    collisions: int
    at_fault: int
    arrived: int
    by_condition: dict[str, float]
    failed: int


def summarise_trial(rows: list[dict], failed: int) -> TrialResult:
    """The trial's numbers from its stored rows."""
    from collections import defaultdict

    by: dict[str, list[float]] = defaultdict(list)
    for r in rows:
        by[condition_name(r["env"], r["density"])].append(r["score"])
    means = {k: sum(v) / len(v) for k, v in sorted(by.items())}
    return TrialResult(
        score=sum(means.values()) / len(means) if means else math.nan, episodes=len(rows),
        collisions=sum(int(r["crashed"]) for r in rows),
        at_fault=sum(int(r["crashed_at_fault"]) for r in rows),
        arrived=sum(int(r["arrived"]) for r in rows),
        by_condition=means, failed=failed)


def condition_name(env: str, density: float) -> str:
    """'highway-v0 d2' for a density other than the env's own, else the env id (a column
    name of trials.csv)."""
    from apf_highway.highway import default_config

    own = default_config(env).get("vehicles_density")
    return env if own is None or float(own) == float(density) else f"{env} d{density:g}"


def run_tune(suite: Suite, controller: str, trials: int, out: Path, *, base: dict | None = None,
             seed: int = 0, workers: int | None = None, backend: str = "local",
             ray_address: str | None = None, quiet: bool = False) -> dict:
    """Run the study in `out` until it holds `trials` finished trials (resuming what is
    there); returns {'ran', 'finished', 'best': (number, score), 'params_file'}."""
    from apf_highway.exports import check_out_dir

    check_controller(controller)
    if isinstance(trials, bool) or not isinstance(trials, int) or trials <= 0:
        raise UsageError(f"--trials {trials!r} must be an integer >= 1")
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise UsageError(f"--seed {seed!r} must be an integer >= 0")
    workers = check_run_options(workers, backend, ray_address)
    base = differing_overrides(base or {})
    space = suite.space or search_space(controller)
    both = sorted(set(base) & set(space))
    if both:
        raise UsageError(f"{both[0]} is both fixed (--params/--set) and searched; drop it from "
                         "one of them")
    trial_specs(suite, controller, base)  # every condition valid before anything is written
    optuna = _import_optuna()
    out = check_out_dir(out)
    out.mkdir(parents=True, exist_ok=True)
    identity = json.dumps({"controller": controller, "suite": suite.fingerprint(),
                           "space": _space_json(space), "base": base, "seed": seed},
                          sort_keys=True, default=str)
    stream = NullStream() if quiet else sys.stderr
    with _exclusive(out / "tune.lock"), ResultsStore(out / "results.sqlite") as store:
        study = optuna.create_study(
            storage=f"sqlite:///{out / 'study.sqlite'}", study_name=STUDY_NAME,
            direction="maximize", load_if_exists=True)
        held = study.user_attrs.get("identity")
        if held is not None and held != identity:
            raise UsageError(f"{out} holds a study of another controller, suite, space, --params "
                             "or --seed; use another --out")
        check_objective(study, out)
        study.set_user_attr("trials_asked", max(trials, study.user_attrs.get("trials_asked", 0)))
        if held is None:
            study.set_user_attr("identity", identity)
            study.set_user_attr("controller", controller)
            study.set_user_attr("no_more_collisions", suite.no_more_collisions)
            study.enqueue_trial(_defaults_in(space))
        distributions = {k: optuna.distributions.FloatDistribution(r.low, r.high, log=r.log)
                         for k, r in space.items()}
        ran, t0 = 0, time.monotonic()
        while True:
            held_trials = study.get_trials(deepcopy=False)
            finished = sum(t.state.is_finished() for t in held_trials)
            running = [t for t in held_trials if t.state == optuna.trial.TrialState.RUNNING]
            if not running and finished >= trials:
                break
            if running:  # cut short by an earlier run: finish it with its own values
                # (FrozenTrial keeps its storage id private; Trial is how a constraint is set)
                trial = optuna.trial.Trial(study, running[0]._trial_id)
            else:
                study.sampler = optuna.samplers.TPESampler(seed=seed + len(held_trials),
                                                           multivariate=True)
                trial = study.ask(distributions)
            number, values = trial.number, trial.params
            started = time.monotonic()
            state, result, reason = _evaluate(suite, controller, {**base, **values}, store,
                                              workers, backend, ray_address, stream)
            wall = time.monotonic() - started
            with signals.held():  # a signal here stops the tune once the trial is told
                study.set_user_attr(f"trial {number}", {
                    "wall_s": wall, "reason": reason,
                    "result": result.__dict__ if result is not None else {}})
                if suite.no_more_collisions and state == "complete":  # TPE reads it
                    trial.set_constraint("collisions", collision_excess(study, number))
                study.tell(number, result.score if state == "complete" else None,
                           state=(optuna.trial.TrialState.COMPLETE if state == "complete"
                                  else optuna.trial.TrialState.FAIL))
                write_outputs(study, out, controller, suite, space, base)
            ran += 1
            left = max(trials - finished - (0 if running else 1), 0)
            rate = (time.monotonic() - t0) / ran
            best = _best(study)
            print(f"trial {number}: {state}"
                  + (f", score {result.score:.4f}" if state == "complete" else f" ({reason})")
                  + ("" if state != "complete" or _feasible(study, number) else
                     f" (not feasible: {collision_excess(study, number):g} collisions more "
                     "than the defaults)")
                  + (f"; best {best[1]:.4f} (trial {best[0]})" if best else "")
                  + f"; {wall:.0f} s; {left} to go, about {left * rate / 60:.0f} min",
                  file=stream, flush=True)
        write_outputs(study, out, controller, suite, space, base)
        finished = sum(t.state.is_finished() for t in study.get_trials(deepcopy=False))
        return {"ran": ran, "finished": finished, "best": _best(study),
                "params_file": out / "params.toml"}


def check_objective(study, out: Path) -> None:
    """UsageError for a study whose trials were scored otherwise than the mean of their
    conditions' means (the episodes' mean, before revision 51ea709): a rerun would mix the
    two objectives."""
    for key, held in study.user_attrs.items():
        result = held.get("result", {}) if key.startswith("trial ") else {}
        means = list(result.get("by_condition", {}).values())
        if means and abs(result["score"] - sum(means) / len(means)) > 1e-9:
            raise UsageError(f"{out} holds a study scored by its episodes' mean (an earlier "
                             "objective); use another --out")


def _import_optuna():
    try:
        import optuna
    except ImportError:
        raise UsageError("tune needs Optuna: pip install '.[tune]'") from None
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    return optuna


def _defaults_in(space: dict[str, SearchRange]) -> dict[str, float]:
    """Trial 0: each searched parameter at its default, where the range holds it."""
    values = {k: float(default_value(k)) for k in space}
    return {k: v for k, v in values.items() if space[k].low <= v <= space[k].high}


def _evaluate(suite, controller, values, store, workers, backend, ray_address, stream):
    """Run one trial's episodes not yet stored; ('complete', result, None), or ('fail',
    result or None, why)."""
    try:
        specs = trial_specs(suite, controller, values)
    except UsageError as exc:  # a combination the parameters' relations refuse
        return "fail", None, f"invalid parameters: {exc}"
    done = store.done_keys()
    todo = [(k, s) for k, s in specs if k not in done]
    try:
        failed = run_into_store(store, todo, workers, backend, ray_address,
                                Progress(len(todo), stream=stream))
    except UsageError as exc:  # values too extreme for the maths: this trial's, not the input's
        return "fail", None, f"refused by an episode: {exc}"
    keys = {k for k, _ in specs}
    rows = [r for r in store.rows() if tuple(r[c] for c in KEY_COLUMNS) in keys]
    result = summarise_trial(rows, failed)
    missing = len(keys) - len({tuple(r[c] for c in KEY_COLUMNS) for r in rows})
    if missing:
        return "fail", result, f"{missing} episodes failed (their errors: results.sqlite)"
    return "complete", result, None


def collision_excess(study, number: int) -> float:
    """The collisions of trial `number` beyond trial 0's (the defaults); 0 before trial 0 is
    known, infinite for a trial without episodes."""
    attrs = study.user_attrs
    first = attrs.get("trial 0", {}).get("result", {}).get("collisions")
    mine = attrs.get(f"trial {number}", {}).get("result", {}).get("collisions")
    if first is None:
        return 0.0
    return math.inf if mine is None else float(mine - first)


def _feasible(study, number: int) -> bool:
    return (not study.user_attrs.get("no_more_collisions")) or collision_excess(
        study, number) <= 0


def _best(study) -> tuple[int, float] | None:
    """(number, score) of the best complete trial (the best feasible one where the suite
    constrains collisions), None before there is one."""
    done = [t for t in study.get_trials(deepcopy=False)
            if t.value is not None and _feasible(study, t.number)]
    if not done:
        return None
    top = max(done, key=lambda t: (t.value, -t.number))
    return top.number, top.value


@contextlib.contextmanager
def _exclusive(path: Path):
    """One tune at a time in a folder (a second would finish the first's running trial)."""
    import fcntl

    with open(path, "w") as fh:
        try:
            fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            raise RunError(f"another tune is running in {path.parent}") from None
        yield


def trial_rows(study) -> list[dict]:
    """One row per trial: TRIAL_COLUMNS, each condition's mean score, the searched values
    (each trial's numbers are kept in the study's user attributes, `trial N`)."""
    rows = []
    attrs = study.user_attrs
    for t in study.get_trials(deepcopy=False):
        record = attrs.get(f"trial {t.number}", {})
        result = record.get("result", {})
        rows.append({"controller": attrs.get("controller", ""), "trial": t.number,
                     "state": t.state.name.lower(),
                     "score": t.value if t.value is not None else "",
                     **{c: result.get(c, "") for c in TRIAL_COLUMNS[4:8]},
                     "wall_s": round(record.get("wall_s", math.nan), 1),
                     "feasible": int(t.value is not None and _feasible(study, t.number)),
                     "asked": attrs.get("trials_asked", ""),
                     **{f"score {k}": v for k, v in result.get("by_condition", {}).items()},
                     **t.params})
    return rows


def write_outputs(study, out: Path, controller: str, suite: Suite, space: dict,
                  base: dict) -> None:
    """trials.csv, params.toml, tune.md and trials.png of the study as it stands."""
    from apf_highway.exports import atomic_save_figure, atomic_write_text, csv_text
    from apf_highway.plotting import tune_figure

    rows = trial_rows(study)
    columns = tuple(dict.fromkeys(c for r in rows for c in r))
    atomic_write_text(out / "trials.csv", csv_text(rows, columns))
    best = _best(study)
    importances = parameter_importances(study)
    if best is not None:
        best_params = study.trials[best[0]].params
        atomic_write_text(out / "params.toml", params_toml(
            {**base, **best_params}, f"apf-highway tune: {controller}, trial {best[0]} of "
            f"{len(rows)}, mean score {best[1]:.4f} over suite {suite.name}"))
    atomic_write_text(out / "tune.md", tune_markdown(rows, controller, suite, space, base, best,
                                                     importances))
    atomic_save_figure(tune_figure(rows, importances), out / "trials.png")


def parameter_importances(study) -> dict[str, float]:
    """Optuna's parameter importances (its default evaluator) once two or more trials are
    complete and differ; {} before."""
    import optuna

    complete = [t for t in study.get_trials(deepcopy=False) if t.value is not None]
    if len(complete) < 2 or len({t.value for t in complete}) < 2:
        return {}
    try:
        return optuna.importance.get_param_importances(study)
    except (RuntimeError, ValueError):  # too few distinct trials for the evaluator
        return {}


def params_toml(values: dict, title: str) -> str:
    """A params file (`--params`): a comment line, then `[section]` tables of `key = value`."""
    by_section: dict[str, list[str]] = {}
    for dotted in sorted(values):
        section, key = split_key(dotted)
        value = values[dotted]
        text = ("true" if value else "false") if isinstance(value, bool) else repr(float(value))
        by_section.setdefault(section, []).append(f"{key} = {text}")
    parts = [f"# {title}"]
    parts += [f"\n[{s}]\n" + "\n".join(lines) for s, lines in by_section.items()]
    return "\n".join(parts) + "\n"


def tune_markdown(rows, controller, suite, space, base, best, importances) -> str:
    """The study in short (no heading: `report include` copies it into a page): budget, the
    best trial against trial 0 (the defaults), overall and on each suite condition, and each
    searched parameter's default, best value, range and importance."""
    from apf_highway.exports import markdown_table

    done = [r for r in rows if r["state"] == "complete"]
    episodes = len(trial_specs(suite, controller, base))
    lines = [f"{controller}: suite {suite.name} ({episodes} episodes a trial; "
             f"{suite.description}); "
             f"{len(rows)} trials of {_asked(rows)} asked, {len(done)} complete; TPE (Optuna), "
             "trial 0 the defaults"
             + ("; a trial with more collisions than the defaults is not feasible."
                if suite.no_more_collisions else ".")
             + (f" Fixed: {', '.join(f'{k} = {v}' for k, v in sorted(base.items()))}."
                if base else ""), ""]
    if best is None:
        return "\n".join(lines) + "No complete trial yet.\n"
    by_number = {r["trial"]: r for r in rows}
    conditions = [c for c in by_number[best[0]] if c.startswith("score ")]
    lines += [markdown_table(
        ["", "trial", "score", *(c.removeprefix("score ") for c in conditions), "collisions",
         "at fault", "arrived"],
        [[name, str(r["trial"]), f"{r['score']:.4f}", *(f"{r[c]:.3f}" for c in conditions),
          str(r["collisions"]), str(r["at_fault"]), str(r["arrived"])]
         for name, r in (("defaults", by_number.get(0)), ("best", by_number[best[0]]))
         if r and r["state"] == "complete"])]
    best_values = by_number[best[0]]
    lines.append(markdown_table(["parameter", "default", "best", "range", "importance"], [
        [f"`{k}`", f"{default_value(k):g}", f"{best_values[k]:.4g}",
         f"{r.low:g} - {r.high:g}{' (log)' if r.log else ''}",
         f"{importances[k]:.2f}" if k in importances else "-"]
        for k, r in space.items()]))
    return "\n".join(lines)


def _asked(rows: list[dict]) -> int:
    """The trials a study was asked for (its rows' `asked`; the rows themselves in a trials.csv
    written before that column)."""
    held = rows[0].get("asked") if rows else None
    return int(held) if held not in (None, "") else len(rows)


def studies_markdown(folders: list[Path]) -> str:
    """One row per tune folder (its trials.csv): the shape, its trials, trial 0 (the defaults)
    against the best trial on the suite (`report tune`)."""
    from apf_highway.exports import markdown_table

    table = []
    for folder in folders:
        path = Path(folder) / "trials.csv"
        try:
            with open(path, newline="") as fh:
                trials = list(csv.DictReader(fh))
        except OSError as exc:
            raise UsageError(f"cannot read {path}: {exc.strerror}") from None
        done = [t for t in trials if t["state"] == "complete"]
        if not done:
            raise UsageError(f"{path} holds no complete trial")
        feasible = [t for t in done if t.get("feasible", "1") == "1"] or done
        best = max(feasible, key=lambda t: (float(t["score"]), -int(t["trial"])))
        first = next((t for t in done if t["trial"] == "0"), None)

        def both(key, first=first, best=best):
            return f"{first[key]} -> {best[key]}" if first else best[key]

        table.append([best["controller"], f"{len(done)} of {_asked(trials)}", best["episodes"],
                      f"{float(first['score']):.4f}" if first else "-",
                      f"{float(best['score']):.4f}", best["trial"], both("collisions"),
                      both("at_fault"), both("arrived")])
    return markdown_table(["controller", "trials complete of asked", "episodes a trial",
                           "defaults' score", "best score", "best trial",
                           "collisions (defaults -> best)", "at fault", "arrived"], table)
