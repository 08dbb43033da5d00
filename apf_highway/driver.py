"""The driver interface: what `episode`, `bench`, `video` and `compare` take.

A driver is any object with

    name: str                          # how tables name it
    env_config(env_id) -> dict         # the highway-env config keys it needs (observation, action)
    reset(env) -> None                 # once per episode, on the freshly reset env
    act(obs) -> action                 # each policy step

(as nuPlan's `AbstractPlanner` or stable-baselines3's `PolicyPredictor` name theirs). The built-in
names are the four APF shapes, `idm-mobil` and the learned `sb3-dqn` (`learned`); any other
driver is named on the command line as `pkg.module:attr`, where `attr` is a driver class or a
callable returning a driver, importable from the current environment. That name is the driver's
key in the results store, so a bench's workers import it again, and paired tests and clips
treat it as they treat a built-in one.
"""

from __future__ import annotations

import importlib
import os
import sys
from typing import Any, Protocol, runtime_checkable

from apf_highway.errors import UsageError
from apf_highway.params import Params

MEMBERS = ("name", "env_config", "reset", "act")
"""What a driver must have."""


@runtime_checkable
class Driver(Protocol):
    """A driver of highway-env's ego (see the module docstring)."""

    name: str

    def env_config(self, env_id: str) -> dict: ...

    def reset(self, env) -> None: ...

    def act(self, obs) -> Any: ...


def is_imported_name(name: str) -> bool:
    """Whether a controller name is a `pkg.module:attr` import path (not a built-in name)."""
    return ":" in name


def import_driver(name: str) -> Driver:
    """The driver `pkg.module:attr` names: `attr` called with no arguments (a class or a
    factory), imported from the current environment or the working folder (as `python -m`
    would find it). UsageError, one line, when the module or attribute does not import or the
    object is not a driver (naming what it lacks)."""
    module_name, _, attr = name.partition(":")
    if not module_name or not attr:
        raise UsageError(f"controller {name!r} is not pkg.module:attr")
    if os.getcwd() not in sys.path:
        sys.path.append(os.getcwd())
    try:
        module = importlib.import_module(module_name)
    except ImportError as exc:
        raise UsageError(f"controller {name!r}: cannot import {module_name!r} ({exc})") from None
    except Exception as exc:  # noqa: BLE001 - the user's module raised on import: one line
        raise UsageError(f"controller {name!r}: importing {module_name!r} raised "
                         f"{type(exc).__name__}: {exc}") from None
    try:
        factory = getattr(module, attr)
    except AttributeError:
        raise UsageError(f"controller {name!r}: {module_name} has no {attr!r}") from None
    if not callable(factory):
        raise UsageError(f"controller {name!r}: {attr!r} is neither a driver class nor a "
                         "callable returning a driver")
    try:
        driver = factory()
    except Exception as exc:  # noqa: BLE001 - the user's code: one line, not a traceback
        raise UsageError(f"controller {name!r}: calling {attr}() failed ({type(exc).__name__}: "
                         f"{exc})") from None
    missing = [m for m in MEMBERS if not hasattr(driver, m)]
    if missing or not isinstance(driver, Driver):
        raise UsageError(f"controller {name!r} made a {type(driver).__name__}, not a driver: "
                         f"it lacks {', '.join(missing) or 'callable members'} (a driver has "
                         f"{', '.join(MEMBERS)})")
    return driver


def make_driver(name: str, params: Params) -> Driver:
    """A driver by controller name: an APF shape or `idm-mobil` with `params`, or an imported
    one (`import_driver`, which takes no parameters of ours)."""
    from apf_highway.controller import APFController
    from apf_highway.fields import SHAPES

    if is_imported_name(name):
        return import_driver(name)
    if name == "sb3-dqn":
        from apf_highway.learned import LearnedDQN

        return LearnedDQN()
    if name == "idm-mobil":
        from apf_highway.highway import IDMReference

        return IDMReference(params.following.v_des_mps)
    if name not in SHAPES:
        raise _unknown(name)
    return APFController(name, params)


def built_in_names() -> tuple[str, ...]:
    """The controllers a bench runs when none are named: the APF shapes and the IDM
    reference."""
    from apf_highway.fields import SHAPES

    return (*SHAPES, "idm-mobil")


LEARNED = ("sb3-dqn",)
"""Learned built-in drivers (`learned`), run only where named."""


def known_names() -> tuple[str, ...]:
    """Every built-in controller name."""
    return (*built_in_names(), *LEARNED)


def check_name(name: str, envs: tuple[str, ...] = ()) -> None:
    """A controller name checked before anything runs: built-in (a learned one on an env it was
    trained for, of `envs`), or an import path that makes a driver (imported once here).
    UsageError otherwise."""
    if is_imported_name(name):
        import_driver(name)
    elif name not in known_names():
        raise _unknown(name)
    elif name in LEARNED:
        from apf_highway.learned import check_env

        for env in envs:
            check_env(name, env)


def _unknown(name: str) -> UsageError:
    return UsageError(f"unknown controller {name!r}; valid: {', '.join(known_names())}, or "
                      "pkg.module:attr for your own driver")
