"""Named parameter sets packaged with the project, one file a shape: `--params tuned`.

`tuned` holds each shape's best trial of `apf-highway tune` on the packaged suite, the same
budget for every shape (docs/tune/README.md), copied from `docs/tune/<shape>/params.toml` into
`apf_highway/tuned/<shape>.toml`. A controller without a file (`idm-mobil`, a learned or a
user's driver) takes no values from a preset.

A run under a preset stores each episode's values themselves (the results store's `params`),
so an edited file never passes for the one a stored row ran; `setting_label` names them back,
so that shapes each at its own preset pair by seed.
"""

from __future__ import annotations

import json
from functools import cache
from importlib.resources import files
from typing import Any

PRESETS = ("tuned",)
PRESET_KEY = "preset"
"""The key that stands for a preset's values in a `setting_label`."""


def is_preset(text: str | None) -> bool:
    """Whether a `--params` value (or an experiment file's `params`) names a preset rather
    than a file: a preset's bare name; a file of that name is given as `./tuned`."""
    return text in PRESETS


@cache
def preset_values(name: str, controller: str) -> dict[str, Any]:
    """The values preset `name` holds for `controller` (empty for a controller without a
    file), checked as a params file is (`params.load_params_file`)."""
    from apf_highway.params import differing_overrides, load_params_file

    path = files("apf_highway") / name / f"{controller}.toml"
    return differing_overrides(load_params_file(path)) if path.is_file() else {}


def setting_label(controller: str, params: str) -> str:
    """A stored row's `params` with the controller's preset values, where the row holds every
    key of a preset, replaced by `"preset": NAME` (a value set over the preset's stays); the
    row's `params` unchanged otherwise. Rows of two shapes each at its own preset, in the same
    env and config, get the same label."""
    from apf_highway.store import canonical_params

    held = json.loads(params or "{}")
    for name in PRESETS:
        values = preset_values(name, controller)
        if values and values.keys() <= held.keys():
            rest = {k: v for k, v in held.items() if not (k in values and values[k] == v)}
            return canonical_params({PRESET_KEY: name, **rest})
    return params
