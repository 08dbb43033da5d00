"""How fast bad input over huge seed lists is refused: `bench --seeds 0:1000000 --baseline nope`
as a user runs it (a fresh process, imports included; target: within 5 s), and the
repeated-seed check over 40,000 seeds in this process (it was quadratic: 46 s).

    python experiments/timing/measure_refusals.py
"""

import subprocess
import sys
import tempfile
import time

from apf_highway.bench import load_experiment
from apf_highway.errors import UsageError


def main() -> int:
    with tempfile.TemporaryDirectory() as tmp:
        start = time.monotonic()
        result = subprocess.run([sys.executable, "-m", "apf_highway.cli", "bench", "--seeds",
                                 "0:1000000", "--baseline", "nope", "--out", f"{tmp}/o"],
                                capture_output=True, text=True)
        wall = time.monotonic() - start
    print(f"bench --seeds 0:1000000 --baseline nope: exit {result.returncode} in {wall:.2f} s "
          "(target: within 5 s)")
    load_experiment(None, {"seeds": "0:1"})  # the env registry's imports, once
    seeds = ",".join(map(str, [*range(40_000), 17]))
    start = time.monotonic()
    try:
        load_experiment(None, {"seeds": seeds})
    except UsageError as exc:
        print(f"40,001 seeds, one repeated: refused in {time.monotonic() - start:.3f} s ({exc})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
