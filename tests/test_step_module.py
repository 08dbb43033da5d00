"""All compiled code lives in `step`, which depends on no other module of the package, so numba's
own per-file cache check is enough: an edit elsewhere recompiles nothing."""

import ast
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

PACKAGE = Path(__file__).parents[1] / "apf_highway"


def test_only_the_step_module_compiles():
    compiling = sorted(p.name for p in PACKAGE.glob("*.py") if "njit" in p.read_text())
    assert compiling == ["step.py"]


def test_the_step_module_imports_nothing_of_the_package():
    tree = ast.parse((PACKAGE / "step.py").read_text())
    imported = [alias.name for node in ast.walk(tree) if isinstance(node, ast.Import)
                for alias in node.names]
    imported += [node.module or "" for node in ast.walk(tree) if isinstance(node, ast.ImportFrom)]
    assert imported and not [m for m in imported if m.startswith(("apf_highway", "."))]


PROBE = """
import numpy as np
from apf_highway import step
step.braking_need(3.0, 2.0)
step.time_gap_share(1.0, 2.0)
kernels = (step.braking_need, step.time_gap_share)
hits = sum(sum(f.stats.cache_hits.values()) for f in kernels)
misses = sum(sum(f.stats.cache_misses.values()) for f in kernels)
print(hits, misses)
"""


def _compile_stats(root: Path) -> tuple[int, int]:
    env = {"PATH": "/usr/bin:/bin", "PYTHONPATH": str(root), "HOME": str(root)}
    out = subprocess.run([sys.executable, "-c", PROBE], env=env, capture_output=True, text=True,
                         check=True, cwd=root)
    hits, misses = out.stdout.split()
    return int(hits), int(misses)


@pytest.mark.episode
def test_an_edit_outside_the_step_module_recompiles_nothing(tmp_path):
    copy = tmp_path / "apf_highway"
    shutil.copytree(PACKAGE, copy, ignore=shutil.ignore_patterns("__pycache__"))
    assert _compile_stats(tmp_path) == (0, 2)  # a fresh copy compiles both
    assert _compile_stats(tmp_path) == (2, 0)  # then loads them from its cache
    for name in ("controller.py", "fields.py", "lane_selection.py", "params.py", "scene.py"):
        with open(copy / name, "a") as fh:
            fh.write("\n# an edit\n")
    assert _compile_stats(tmp_path) == (2, 0)
    with open(copy / "step.py", "a") as fh:  # the check can fail: an edit here recompiles
        fh.write("\n# an edit\n")
    assert _compile_stats(tmp_path) == (0, 2)


def test_without_a_cache_location_the_kernels_compile_uncached_with_one_warning(capsys):
    """numba finds no cache folder for a function without a source file, as for a read-only
    install without a writable home: the kernel still compiles, and one line says so."""
    from apf_highway import step

    namespace: dict = {}
    exec("def twice(x):\n    return 2 * x\n", namespace)  # no file: numba has no cache locator
    step._jit.warned = False
    kernel = step._jit(namespace["twice"])
    assert kernel(21) == 42
    assert step._jit(namespace["twice"])(1) == 2  # warned once only
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "no writable numba cache" in err
