"""Load a tool (`apf_highway.tools.NAME`) or a script of experiments/timing or experiments/studies
as a module, for the tests that call its functions."""

import importlib
import importlib.util
from pathlib import Path

EXPERIMENTS = Path(__file__).parents[1] / "experiments"
TOOLS = Path(__file__).parents[1] / "apf_highway" / "tools"


def load(name: str):
    """apf_highway/tools/NAME.py (imported as the package's module), else
    experiments/{timing,studies}/NAME.py as a module."""
    if (TOOLS / f"{name}.py").is_file():
        return importlib.import_module(f"apf_highway.tools.{name}")
    path = next(p for p in (EXPERIMENTS / "timing" / f"{name}.py",
                            EXPERIMENTS / "studies" / f"{name}.py") if p.is_file())
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module
