"""Reading the project's TOML inputs (experiments, tuning suites, params files, scenarios) with
one clear line for a file that cannot be read or parsed."""

from __future__ import annotations

import tomllib
from pathlib import Path

from apf_highway.errors import UsageError


def read_toml(path: str | Path, what: str) -> dict:
    """The tables of the TOML file at `path` (`what` names it in errors: "experiment file");
    UsageError, one line, if it cannot be read, is not UTF-8 TOML or nests too deep."""
    try:
        with open(path, "rb") as fh:
            return tomllib.load(fh)
    except OSError as exc:
        raise UsageError(f"cannot read {what} {path}: {exc.strerror}") from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise UsageError(f"malformed {what} {path}: {exc}") from None
    except RecursionError:  # tomllib recurses once per nesting level
        raise UsageError(f"malformed {what} {path}: nested too deep") from None
