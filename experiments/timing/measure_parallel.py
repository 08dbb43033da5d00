"""Parallel efficiency of the local backend: the same 20-episode highway-fast-v0 bench with 1 and
with 2 workers, in one run. Prints both wall times and their ratio (target: <= 0.6).

    python experiments/timing/measure_parallel.py
"""

import tempfile
from pathlib import Path

from apf_highway.bench import Experiment, run_bench

EXPERIMENT = Experiment(envs=("highway-fast-v0",), controllers=("focal-relative",),
                        seeds=tuple(range(3000, 3020)))

with tempfile.TemporaryDirectory() as tmp:
    one = run_bench(EXPERIMENT, Path(tmp) / "one", workers=1, quiet=True)["wall_s"]
    two = run_bench(EXPERIMENT, Path(tmp) / "two", workers=2, quiet=True)["wall_s"]
print(f"20 episodes: 1 worker {one:.1f} s, 2 workers {two:.1f} s, ratio {two / one:.2f}")
