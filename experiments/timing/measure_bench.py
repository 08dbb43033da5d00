"""How much faster `make bench` runs on the fast simulator: the same slice of every experiment
file `make bench` runs, from scratch, on highway-env's stock road and observation and on the fast
ones, file by file and one after the other, in one run.

    python experiments/timing/measure_bench.py [--fraction 0.1] [--workers 2]

The slice keeps the first `fraction` of each file's seeds (at least one), with every env,
density, controller and sweep value, so it has make bench's mix of episodes. Prints each file's
wall times and the totals with their ratio; the last line scales both up to the full seed
lists, file by file (an estimate, labelled as such). Exit 2 on bad input.
"""

import argparse
import math
import re
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

from apf_highway.bench import load_experiment, run_bench
from apf_highway.errors import UsageError

ROOT = Path(__file__).resolve().parents[2]


def bench_files(makefile: Path = ROOT / "Makefile") -> list[Path]:
    """The experiment files of the Makefile's `bench` target, in its order."""
    recipe = re.search(r"^bench:.*\n((?:\t.*\n)+)", makefile.read_text(), re.MULTILINE)
    if recipe is None:
        raise UsageError(f"{makefile} has no bench target")
    return [ROOT / p for p in re.findall(r"bench (experiments/\S+\.toml)", recipe.group(1))]


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--fraction", type=float, default=0.1)
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args(argv)
    try:
        if not 0 < args.fraction <= 1:
            raise UsageError(f"--fraction {args.fraction} must be in (0, 1]")
        files = bench_files()
        experiments = [load_experiment(str(f), {})[0] for f in files]
    except UsageError as exc:
        print(f"measure_bench: {exc}", file=sys.stderr)
        return 2
    total = {True: 0.0, False: 0.0}
    scaled = {True: 0.0, False: 0.0}  # each file's time x (its episodes / its slice's)
    sliced_eps = full_eps = 0
    with tempfile.TemporaryDirectory() as tmp:
        for path, exp in zip(files, experiments, strict=True):
            keep = max(1, math.ceil(len(exp.seeds) * args.fraction))
            part = replace(exp, seeds=exp.seeds[:keep])
            sliced_eps += part.size()
            full_eps += exp.size()
            wall = {}
            for stock in (True, False):
                out = Path(tmp) / f"{path.stem}_{'stock' if stock else 'fast'}"
                t0 = time.monotonic()
                run_bench(replace(part, stock_sim=stock), out, workers=args.workers, quiet=True)
                wall[stock] = time.monotonic() - t0
                total[stock] += wall[stock]
                scaled[stock] += wall[stock] * exp.size() / part.size()
            print(f"{path.name}: {part.size()} of {exp.size()} episodes, stock "
                  f"{wall[True]:.1f} s, fast {wall[False]:.1f} s, ratio "
                  f"{wall[False] / wall[True]:.2f}", flush=True)
    print(f"all {len(files)} files, {sliced_eps} episodes, {args.workers} workers: stock "
          f"{total[True] / 60:.1f} min, fast {total[False] / 60:.1f} min, fast / stock "
          f"{total[False] / total[True]:.2f} ({total[True] / total[False]:.2f}x faster)")
    print(f"estimate for the full make bench ({full_eps} episodes; each file's time scaled by "
          f"its episodes): stock {scaled[True] / 60:.0f} min, fast {scaled[False] / 60:.0f} min")
    return 0


if __name__ == "__main__":
    sys.exit(main())
