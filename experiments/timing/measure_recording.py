"""Cost of recording: the same highway-v0 episode without and with video (overlay on), in one
run. Prints both wall times and their ratio (target: <= 2).

    python experiments/timing/measure_recording.py [SEED]
"""

import sys
import tempfile
import time
from pathlib import Path

from apf_highway.episode import EpisodeSpec, run_episode
from apf_highway.video import record_episode

spec = EpisodeSpec("highway-v0", "focal-relative", int(sys.argv[1]) if len(sys.argv) > 1 else 1000)
t0 = time.perf_counter()
run_episode(spec)
plain = time.perf_counter() - t0
with tempfile.TemporaryDirectory() as tmp:
    t0 = time.perf_counter()
    _, timing = record_episode(spec, Path(tmp) / "clip.mp4")
    recorded = time.perf_counter() - t0
print(f"seed {spec.seed}: without video {plain:.1f} s, with video {recorded:.1f} s "
      f"({timing['frames']} frames), ratio {recorded / plain:.2f}")
