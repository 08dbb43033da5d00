"""How long building a large sweep takes: 5 keys x 10 values = 100,000 episodes (none runs).

    python experiments/timing/measure_sweep_build.py
"""

import time

from apf_highway.bench import Experiment

KEYS = {"field.kv": (0.0, 0.1), "field.k_rep": (0.5, 0.1), "road.k_lane": (0.5, 0.05),
        "road.k_speed": (0.5, 0.05), "lanes.lane_gain_mps": (1.0, 0.1)}
SWEEP = {key: [start + step * i for i in range(10)] for key, (start, step) in KEYS.items()}

if __name__ == "__main__":
    exp = Experiment(envs=("highway-fast-v0",), controllers=("focal-relative",), seeds=(1000,),
                     sweep=SWEEP)
    t0 = time.perf_counter()
    specs = list(exp.specs())
    t1 = time.perf_counter()
    exp.fingerprint()
    t2 = time.perf_counter()
    print(f"{len(specs)} episodes built in {t1 - t0:.1f} s "
          f"({1e6 * (t1 - t0) / len(specs):.0f} us each); fingerprint {t2 - t1:.2f} s")
