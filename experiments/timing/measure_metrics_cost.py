"""What the nuPlan-style metrics (comfort, projected time to collision, at-fault rule) add to an
episode's wall time: the same episodes with the full recorder and with those parts switched off,
alternating, in one run.

    python experiments/timing/measure_metrics_cost.py [--env highway-v0] [--seeds 1000:1004]
"""

import argparse
import sys
import time

import numpy as np

from apf_highway import metrics
from apf_highway.bench import parse_seeds
from apf_highway.comfort import Comfort
from apf_highway.episode import EpisodeSpec, run_episode
from apf_highway.errors import UsageError


def _wall(spec: EpisodeSpec) -> float:
    t0 = time.perf_counter()
    run_episode(spec)
    return time.perf_counter() - t0


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", default="highway-v0")
    parser.add_argument("--seeds", default="1000:1004")
    args = parser.parse_args(argv)
    try:
        seeds = parse_seeds(args.seeds)
    except UsageError as exc:
        print(f"measure_metrics_cost: {exc}", file=sys.stderr)
        return 2
    full_ttc, full_comfort = metrics.safety.projected_ttc, metrics.comfort
    off_comfort = Comfort(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, True)
    run_episode(EpisodeSpec(args.env, "focal-relative", seeds[0]))  # compile, warm caches
    with_metrics, without = [], []
    for seed in seeds:
        spec = EpisodeSpec(args.env, "focal-relative", seed)
        metrics.safety.projected_ttc, metrics.comfort = full_ttc, full_comfort
        with_metrics.append(_wall(spec))
        metrics.safety.projected_ttc = lambda *a, **k: np.inf
        metrics.comfort = lambda *a, **k: off_comfort
        without.append(_wall(spec))
    metrics.safety.projected_ttc, metrics.comfort = full_ttc, full_comfort
    ratios = np.array(with_metrics) / np.array(without)
    print(f"{len(seeds)} episodes of {args.env}: median wall {np.median(with_metrics):.2f} s "
          f"with the metrics, {np.median(without):.2f} s without; ratio median "
          f"{np.median(ratios):.3f} (range {ratios.min():.3f}-{ratios.max():.3f})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
