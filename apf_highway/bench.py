"""Benchmarks and sweeps: experiment -> grid of episodes -> results store -> exports.

An experiment (TOML file and/or CLI flags, flags win) names envs, controllers, seeds, densities
and a parameter grid (`sweep`: key -> list of values; several keys form their product).
"""

from __future__ import annotations

import itertools
import json
import math
import os
import signal
import sys
import time
from collections import Counter
from collections.abc import Iterable, Iterator
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from dataclasses import dataclass, field, replace
from pathlib import Path

from apf_highway import signals
from apf_highway.compare import DEFAULT_BASELINE
from apf_highway.episode import CONTROLLERS, EpisodeSpec, run_episode
from apf_highway.errors import RunError, UsageError
from apf_highway.params import Params, differing_overrides, normalise_overrides, split_key
from apf_highway.store import ResultsStore, canonical_params
from apf_highway.tomlfile import read_toml

EXPERIMENT_KEYS = ("envs", "controllers", "seeds", "densities", "params", "set", "sweep", "env",
                   "workers", "backend", "baseline", "stock_sim", "description")
STOCK_SIM_KEY = "sim.stock"
"""A row run on highway-env's own road carries `"sim.stock": true` in its params; rows without it
ran on `fast_road.FastRoad` (verified to drive the same episodes)."""
LARGE_EXPERIMENT = 10_000
"""Above this many episodes a bench says that it is building them (it takes seconds)."""
MAX_SEEDS = 1_000_000
"""The most seeds one experiment may name."""
MAX_SEED = 2**63 - 1
"""The largest seed: the results store keeps seeds as SQLite integers (64-bit, signed)."""
ENV_KEY_PREFIX = "env."
"""Env config keys stand in a row's `params` as `env.KEY`, beside the parameter overrides."""


@dataclass(frozen=True)
class Experiment:
    """What a bench runs. seeds: explicit list; sweep: key -> values (grid); fixed: key -> value."""

    envs: tuple[str, ...] = ("highway-fast-v0",)
    controllers: tuple[str, ...] = CONTROLLERS
    seeds: tuple[int, ...] = tuple(range(1000, 1010))
    densities: tuple[float | None, ...] = (None,)
    fixed: dict = field(default_factory=dict)
    sweep: dict = field(default_factory=dict)
    env_config: dict = field(default_factory=dict)
    stock_sim: bool = False
    description: str = ""
    preset: str | None = None
    """A named parameter set (`presets`): each controller's own values under fixed and sweep."""

    def grid(self) -> list[dict]:
        """Every parameter override dict of the sweep (one empty dict without a sweep)."""
        keys = sorted(self.sweep)
        combos = itertools.product(*(self.sweep[k] for k in keys))
        return [{**self.fixed, **dict(zip(keys, c, strict=True))} for c in combos]

    def size(self) -> int:
        """How many episodes the experiment names."""
        combos = math.prod(len(v) for v in self.sweep.values())
        return (len(self.envs) * len(self.densities) * combos * len(self.controllers)
                * len(self.seeds))

    def specs(self) -> Iterator[tuple[tuple, EpisodeSpec]]:
        """(store key, spec) of every episode, in a stable order. Each parameter combination is
        validated (and its `Params` built) once, so an invalid one raises UsageError before any
        episode is yielded."""
        from apf_highway.highway import check_env_config, default_config

        conditions = []
        for env in self.envs:
            env_config = check_env_config(env, self.env_config)
            env_part = {f"{ENV_KEY_PREFIX}{k}": v for k, v in env_config.items()}
            if self.stock_sim:
                env_part[STOCK_SIM_KEY] = True
            for density in self.densities:
                if density is not None and "vehicles_density" not in default_config(env):
                    raise UsageError(f"{env} has no vehicles_density; drop the density for it")
                dens = density if density is not None else default_config(env).get(
                    "vehicles_density", 0.0)
                for overrides in self.grid():
                    for controller in self.controllers:
                        values = {**self.preset_values(controller), **overrides}
                        conditions.append((env, density, float(dens), controller, canonical_params(
                            {**differing_overrides(values), **env_part}),
                            Params().with_overrides(values), env_config))
        for env, density, dens, controller, key_params, params, env_config in conditions:
            for seed in self.seeds:
                key = (controller, env, dens, key_params, int(seed))
                yield key, EpisodeSpec(env, controller, int(seed), density, params, env_config,
                                       self.stock_sim)

    def preset_values(self, controller: str) -> dict:
        """The preset's values for `controller` (none without a preset)."""
        from apf_highway.presets import preset_values

        return preset_values(self.preset, controller) if self.preset else {}

    def fingerprint(self) -> str:
        """What makes two runs the same experiment: everything but the seeds (so a run can be
        extended with more seeds in the same folder), with values normalised (`field.kv=0.2` is
        `0.20`; no density is the env's default density)."""
        from apf_highway.highway import check_env_config, default_config

        densities = {env: [d if d is not None else float(default_config(env).get(
            "vehicles_density", 0.0)) for d in self.densities] for env in self.envs}
        return json.dumps({
            "envs": sorted(self.envs), "controllers": sorted(self.controllers),
            "densities": densities, "fixed": differing_overrides(self.fixed),
            "sweep": {k: sorted(normalise_overrides({k: v})[k] for v in vs)
                      for k, vs in self.sweep.items()},
            "env": {env: check_env_config(env, self.env_config) for env in self.envs},
            **({"stock_sim": True} if self.stock_sim else {}),
            **({"preset": self.preset} if self.preset else {}),
        }, sort_keys=True, default=str)


def parse_seeds(text: str) -> tuple[int, ...]:
    """'A:B' -> A..B-1 (a Python range); '1,4,9' -> those seeds. UsageError if empty, bad, too
    many (`MAX_SEEDS`), negative or past `MAX_SEED`."""
    text = str(text).strip()
    try:
        if ":" in text:
            lo, hi = (int(p) for p in text.split(":", 1))
            count = max(hi - lo, 0)  # len(range) overflows past 2**63
        else:
            seeds = tuple(int(p) for p in text.split(",") if p.strip())
            lo, hi, count = min(seeds, default=0), max(seeds, default=0) + 1, len(seeds)
    except ValueError:
        raise UsageError(f"--seeds {text!r} is not A:B or a comma list of integers") from None
    if count > MAX_SEEDS:
        raise UsageError(f"--seeds {text!r} names {count} seeds; at most {MAX_SEEDS}")
    if not count:
        raise UsageError(f"--seeds {text!r} is empty; use A:B with A < B, e.g. 1000:1020")
    if lo < 0:
        raise UsageError(f"--seeds {text!r} has a negative seed; seeds are >= 0")
    if hi - 1 > MAX_SEED:
        raise UsageError(f"--seeds {text!r} has a seed past {MAX_SEED} (2**63 - 1), the largest "
                         "the results store keeps")
    return tuple(range(lo, hi)) if ":" in text else seeds


def parse_values(key: str, text) -> list:
    """A sweep value list: TOML list, or CLI 'v1,v2'. Each value is validated against key."""
    values = text if isinstance(text, list) else [v for v in str(text).split(",") if v != ""]
    if not values:
        raise UsageError(f"--set {key}= has no value")
    for v in values:  # validate each value now, so a bad one fails before any episode runs
        Params().with_overrides({key: v})
    normal = [normalise_overrides({key: v})[key] for v in values]
    repeated = sorted({str(v) for v, n in Counter(normal).items() if n > 1})
    if repeated:
        raise UsageError(f"--set {key} repeats the value {', '.join(repeated)} (as given: "
                         f"{', '.join(map(str, values))}); each value runs once")
    return values


def load_experiment(path: str | None, overrides: dict) -> tuple[Experiment, dict]:
    """Experiment from an optional TOML file, then CLI overrides (None = not given).

    Returns the experiment and the run options (workers, backend) found in the file.
    """
    data = read_toml(path, "experiment file") if path else {}
    if path:
        check_experiment_keys(data, path, EXPERIMENT_KEYS)
    return experiment_from_data(data, path, overrides)


def check_experiment_keys(data: dict, where: str, valid: tuple[str, ...]) -> None:
    """Refuse keys outside `valid` and a `set`, `sweep` or `env` that is not a table."""
    unknown = set(data) - set(valid)
    if unknown:
        raise UsageError(f"{where}: unknown key(s) {', '.join(sorted(unknown))}; valid: "
                         f"{', '.join(valid)}")
    for table in ("set", "sweep", "env"):
        if not isinstance(data.get(table, {}), dict):
            raise UsageError(f"{where}: '{table}' must be a table of parameter = value(s), "
                             f'e.g. [{table}] "field.kv" = 0.2')


def experiment_from_data(data: dict, path: str | None, overrides: dict
                         ) -> tuple[Experiment, dict]:
    """`load_experiment` on tables already read (`data`, from the file at `path`)."""
    merged = {**data, **{k: v for k, v in overrides.items() if v is not None}}
    exp = Experiment()
    if "envs" in merged:
        exp = replace(exp, envs=tuple(_as_list(merged["envs"])))
    if "controllers" in merged:
        exp = replace(exp, controllers=tuple(_as_list(merged["controllers"])))
    if "seeds" in merged:
        seeds = merged["seeds"]
        if not isinstance(seeds, str | list) or (isinstance(seeds, list) and not all(
                isinstance(x, int) and not isinstance(x, bool) for x in seeds)):
            raise UsageError(f"seeds {seeds!r} must be \"A:B\" or a list of integers")
        exp = replace(exp, seeds=parse_seeds(seeds if isinstance(seeds, str)
                                             else ",".join(map(str, seeds))))
    if "densities" in merged:
        exp = replace(exp, densities=tuple(_density(d) for d in _as_list(merged["densities"])))
    fixed, sweep = {}, {}
    from_file = {}
    preset = overrides.get("preset")
    if "params" in data:  # a preset or a params file, relative to the experiment file
        if not isinstance(data["params"], str):
            raise UsageError(f"{path}: params = {data['params']!r} must be a params file's path "
                             "or a preset's name")
        from apf_highway.params import load_params_file
        from apf_highway.presets import is_preset

        if is_preset(data["params"]):
            preset = preset or data["params"]
        else:
            from_file = load_params_file(Path(path).parent / data["params"])
    for key, value in {**from_file, **data.get("set", {}),
                       **(overrides.get("set") or {})}.items():
        split_key(key)
        values = parse_values(key, value)
        if len(values) == 1:
            fixed[key] = values[0]
        else:
            sweep[key] = values
    for key, values in data.get("sweep", {}).items():
        split_key(key)
        if key in fixed or key in sweep:
            raise UsageError(f"{key} is both set and swept; give it in one place")
        sweep[key] = parse_values(key, values)
    env_config = {**data.get("env", {}), **(overrides.get("env") or {})}
    stock_sim = merged.get("stock_sim", False)
    if not isinstance(stock_sim, bool):
        raise UsageError(f"stock_sim = {stock_sim!r} must be true or false")
    exp = replace(exp, fixed=fixed, sweep=sweep, env_config=env_config, stock_sim=stock_sim,
                  description=data.get("description", ""), preset=preset)
    _check_names(exp)
    _check_unique(exp)
    return exp, {"workers": merged.get("workers"), "backend": merged.get("backend"),
                 "baseline": merged.get("baseline")}


def _check_unique(exp: Experiment) -> None:
    """Refuse an empty or repeated env, controller, seed or density: a repeat would run twice
    for one stored row (a count per value: linear in the number of seeds)."""
    for name, values in (("envs", exp.envs), ("controllers", exp.controllers),
                         ("seeds", exp.seeds), ("densities", exp.densities)):
        if not values:
            raise UsageError(f"{name} is empty; name at least one")
        repeated = sorted(str(v) for v, n in Counter(values).items() if n > 1)
        if repeated:
            raise UsageError(f"{name} repeats {', '.join(repeated)}")


def _as_list(value) -> list:
    return value if isinstance(value, list) else [v for v in str(value).split(",") if v]


def _density(value) -> float:
    if isinstance(value, bool):
        raise UsageError(f"density {value!r} is not a number")
    try:
        d = float(value)
    except (TypeError, ValueError):
        raise UsageError(f"--density {value!r} is not a number") from None
    if not (d > 0 and math.isfinite(d)):
        raise UsageError(f"--density {value!r} must be a finite number > 0")
    return d


def spec_from_row(row: dict) -> EpisodeSpec:
    """The episode a stored row (a results.sqlite or episodes.csv row) ran: its controller, env,
    seed, density (none for an env without `vehicles_density`), parameter overrides, env config
    keys (`env.KEY`) and road (`sim.stock`). Episodes are deterministic, so rerunning it
    reproduces the row."""
    from apf_highway.highway import default_config

    values = json.loads(row["params"] or "{}")
    stock = bool(values.pop(STOCK_SIM_KEY, False))
    env_config = {k[len(ENV_KEY_PREFIX):]: v for k, v in values.items()
                  if k.startswith(ENV_KEY_PREFIX)}
    overrides = {k: v for k, v in values.items() if not k.startswith(ENV_KEY_PREFIX)}
    env = row["env"]
    density = float(row["density"]) if "vehicles_density" in default_config(env) else None
    return EpisodeSpec(env, row["controller"], int(row["seed"]), density,
                       Params().with_overrides(overrides), env_config, stock)


def _check_names(exp: Experiment) -> None:
    from apf_highway.driver import check_name
    from apf_highway.envs import check_env

    for c in exp.controllers:
        check_name(c, exp.envs)
    for e in exp.envs:
        check_env(e)


def _run_one(item: tuple[tuple, EpisodeSpec]) -> tuple[tuple, object, str | UsageError | None]:
    """Worker: run one episode, never raise: an error is returned, as text to store, or as the
    UsageError itself where the input is bad (a driver's action outside the action space, a
    parameter too extreme for the maths), which stops the bench with nothing stored for it."""
    key, spec = item
    try:
        return key, run_episode(spec), None
    except UsageError as exc:
        return key, None, UsageError(str(exc))
    except Exception as exc:  # noqa: BLE001 - a failed episode must not stop the sweep
        return key, None, f"{type(exc).__name__}: {exc}"


class NullStream:
    """A stream that swallows progress output (--quiet)."""

    def write(self, _text: str) -> None: ...

    def flush(self) -> None: ...

    def isatty(self) -> bool:
        return False


class Progress:
    """Episodes done, rate and ETA: a bar on a terminal, plain lines otherwise."""

    def __init__(self, total: int, stream=sys.stderr) -> None:
        self.total, self.done, self.failed = total, 0, 0
        self.start = time.monotonic()
        self.stream = stream
        self.tty = stream.isatty()
        self.last_line = 0.0

    def step(self, failed: bool) -> None:
        self.done += 1
        self.failed += int(failed)
        elapsed = time.monotonic() - self.start
        rate = self.done / max(elapsed, 1e-9)
        eta = (self.total - self.done) / max(rate, 1e-9)
        text = (f"{self.done}/{self.total} episodes, {rate * 60:.1f}/min, ETA {eta:.0f} s"
                + (f", {self.failed} failed" if self.failed else ""))
        if self.tty:
            width = 30
            filled = int(width * self.done / max(self.total, 1))
            self.stream.write(f"\r[{'#' * filled}{'.' * (width - filled)}] {text}")
            if self.done == self.total:
                self.stream.write("\n")
        elif self.done == self.total or time.monotonic() - self.last_line > 10:
            self.stream.write(text + "\n")
            self.last_line = time.monotonic()
        self.stream.flush()


def check_baseline(exp: Experiment, baseline: str | None) -> str:
    """The paired comparisons' baseline: `baseline`, which must be one of the experiment's
    controllers, or `compare.DEFAULT_BASELINE` (no comparison when the experiment lacks it)."""
    if baseline is None:
        return DEFAULT_BASELINE
    if baseline not in exp.controllers:
        raise UsageError(f"--baseline {baseline!r} is not among the controllers "
                         f"{', '.join(exp.controllers)}")
    return baseline


def run_bench(exp: Experiment, out: Path, workers: int | None = None, backend: str = "local",
              ray_address: str | None = None, force: bool = False, quiet: bool = False,
              baseline: str | None = None) -> dict:
    """Run every episode of `exp` not yet in out/results.sqlite, then write the exports (with
    the paired comparisons against `baseline`, see `check_baseline`).

    Returns counts: {'total', 'skipped', 'ran', 'failed', 'wall_s'} and the summary rows
    ('summary', `exports.summarise`).
    """
    from apf_highway.exports import check_out_dir, write_exports

    out = check_out_dir(out)
    baseline = check_baseline(exp, baseline)
    workers = check_run_options(workers, backend, ray_address)
    if not quiet and exp.size() > LARGE_EXPERIMENT:
        print(f"apf-highway: building {exp.size()} episodes ...", file=sys.stderr, flush=True)
    specs = list(exp.specs())  # validates every combination before anything is written
    fingerprint = exp.fingerprint()
    with ResultsStore(out / "results.sqlite") as store:
        previous = store.get_meta("experiment")
        if previous is not None and previous != fingerprint and not force:
            raise UsageError(f"{out} holds results of a different experiment; use another --out "
                             "or --force to add to it")
        store.set_meta("experiment", fingerprint)
        done = store.done_keys()
        todo = [(k, s) for k, s in specs if k not in done]
        total = len(specs)
        t0 = time.monotonic()
        failed = run_into_store(store, todo, workers, backend, ray_address,
                                Progress(len(todo), stream=NullStream() if quiet else sys.stderr))
        wall = time.monotonic() - t0
        summary = write_exports(store, out, exp, baseline)
    return {"total": total, "skipped": total - len(todo), "ran": len(todo), "failed": failed,
            "wall_s": wall, "summary": summary}


def run_into_store(store: ResultsStore, todo: list, workers: int, backend: str,
                   ray_address: str | None, progress: Progress) -> int:
    """Run (key, `EpisodeSpec`) items with the local pool or Ray, each stored as it finishes;
    the number that failed. A `UsageError` of an episode (bad input) stops the run."""
    failed = 0
    runner = _run_ray if backend == "ray" else run_local
    for key, metrics, error in runner(todo, workers, ray_address):
        if isinstance(error, UsageError):
            raise error
        with signals.held():  # a signal here stops the run once the row is stored
            store.record(key, metrics, error)
        failed += error is not None
        progress.step(error is not None)
    return failed


def check_run_options(workers, backend: str, ray_address: str | None) -> int:
    """The worker count (default: the cores) once `workers`, `backend` and `ray_address` are
    checked; UsageError (RunError for a Ray address that does not answer) otherwise."""
    if workers is None:
        workers = os.cpu_count() or 1
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise UsageError(f"workers {workers!r} must be an integer >= 1")
    if backend not in ("local", "ray"):
        raise UsageError(f"backend {backend!r} is unknown; valid: local, ray")
    if ray_address and backend != "ray":
        raise UsageError("--ray-address needs --backend ray")
    if backend == "ray":
        check_ray_address(ray_address)
    return workers


def _worker_init() -> None:
    """In each pool worker: die with the parent (Linux parent-death signal; a killed bench
    leaves no worker behind), and take SIGTERM's default action again (the CLI's handler that
    turns it into Ctrl-C is for the parent)."""
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent handles Ctrl-C for the pool
    try:
        import ctypes

        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(PR_SET_PDEATHSIG, signal.SIGKILL)
    except (OSError, AttributeError):  # not Linux: the pipe to the parent still ends the worker
        pass
    if os.getppid() == 1:  # the parent died before the signal was armed
        os._exit(1)


PR_SET_PDEATHSIG = 1
"""Linux prctl option: the signal a process gets when its parent dies."""


def run_local(todo: list, workers: int, _address=None) -> Iterable:
    """Run (key, `EpisodeSpec`) items in a pool of `workers` local processes (in this one for 1),
    yielding (key, metrics, error) as each finishes; interrupted, the pool's processes stop at
    once (the ones finished are yielded already). `_address` keeps the Ray runner's signature."""
    workers = min(workers, len(todo))  # never more processes than episodes
    if workers <= 1:
        yield from map(_run_one, todo)
        return
    pool = ProcessPoolExecutor(max_workers=workers, initializer=_worker_init)
    try:
        pending = {pool.submit(_run_one, item) for item in todo[: 2 * workers]}
        queue = iter(todo[2 * workers:])
        while pending:
            finished, pending = wait(pending, return_when=FIRST_COMPLETED)
            for fut in finished:
                yield fut.result()
                nxt = next(queue, None)
                if nxt is not None:
                    pending.add(pool.submit(_run_one, nxt))
        pool.shutdown()
    finally:  # interrupted: the finished episodes are stored already; stop the rest now
        for process in list((getattr(pool, "_processes", None) or {}).values()):
            process.terminate()
        pool.shutdown(wait=False, cancel_futures=True)


RAY_PROBE_S = 5.0
"""How long `check_ray_address` waits for a Ray cluster's address to answer [s]."""


def check_ray_address(address: str | None) -> None:
    """Before anything is written: a `--ray-address` host:port (or ray://host:port) must take
    a connection within `RAY_PROBE_S`, else RunError naming the address and the cause (Ray's
    own join would wait minutes, logging as it goes). None, 'auto' and 'local' are Ray's own
    choices and pass."""
    if address is None or address in ("auto", "local"):
        return
    hostport = address.removeprefix("ray://")
    host, sep, port = hostport.rpartition(":")
    if not sep or not port.isdigit() or not 0 < int(port) < 65536 or not host:
        raise UsageError(f"--ray-address {address!r} is not host:port (e.g. 127.0.0.1:6379), "
                         "ray://host:port, auto or local")
    import socket

    try:
        with socket.create_connection((host.strip("[]"), int(port)), timeout=RAY_PROBE_S):
            pass
    except OSError as exc:
        cause = "no answer" if isinstance(exc, TimeoutError) else (exc.strerror or str(exc))
        raise RunError(f"--ray-address {address}: the Ray cluster does not answer ({cause} "
                       f"within {RAY_PROBE_S:g} s); start it (ray start --head) or drop "
                       "--ray-address") from None


def _run_ray(todo: list, workers: int, address: str | None) -> Iterable:
    try:
        import ray
    except ImportError:
        raise UsageError("--backend ray needs Ray: pip install '.[ray]'") from None
    if not ray.is_initialized():
        import logging

        ray.init(address=address, num_cpus=None if address else workers,
                 include_dashboard=False, log_to_driver=False, logging_level=logging.ERROR)
    remote = ray.remote(_run_one)
    refs = [remote.remote(item) for item in todo]
    while refs:
        ready, refs = ray.wait(refs, num_returns=1)
        yield ray.get(ready[0])
