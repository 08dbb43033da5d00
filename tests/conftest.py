"""Test-wide settings: Hypothesis without its per-example deadline (a kernel's first call
compiles it, which takes seconds on a loaded machine; speed is measured in benchmarks, never in
a test)."""

from hypothesis import settings

settings.register_profile("apf-highway", deadline=None)
settings.load_profile("apf-highway")
