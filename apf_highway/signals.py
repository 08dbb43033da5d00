"""One handler for SIGINT and SIGTERM, honoured in every phase of a command.

The console script installs it first thing (`console`, before the CLI's imports), in the held
state: a signal that arrives while the command is still importing is only noted, and `release`
raises it as `KeyboardInterrupt` once the CLI's own `try` is there to turn it into exit 130 (no
traceback). After `release` a signal raises `KeyboardInterrupt` at once, wherever
the command is (an episode, the exports, a wait on a locked store), except inside `held()`:
there it is noted and raised when the block ends, so a results row being written is either
stored whole or not at all. Waits that may last call `check`, which raises a noted signal even
inside `held()` (a wait has nothing half done).
"""

from __future__ import annotations

import contextlib
import signal
from collections.abc import Iterator

HANDLED = (signal.SIGINT, signal.SIGTERM)

_holds = 0
"""How many `held()` blocks (and the held state from `install` to `release`) are open."""
_pending: int | None = None
"""The signal noted while held, if any."""
_raised = False
"""Whether a signal has been raised as `KeyboardInterrupt` since `install`."""


def _handler(signum: int, _frame) -> None:
    global _pending
    if _holds:
        _pending = signum
        return
    _interrupt(signum)


def _interrupt(signum: int) -> None:
    global _raised
    _raised = True
    raise KeyboardInterrupt(f"signal {signum}")


def interrupted() -> bool:
    """Whether a signal was raised since `install`: an error that follows it may be the
    interrupt itself, turned into another exception by the code it cut (a C extension's module
    initialisation reports `ImportError: initialization failed`)."""
    return _raised


def install() -> None:
    """Handle SIGINT and SIGTERM here, held until `release`."""
    global _holds, _pending, _raised
    _holds, _pending, _raised = 1, None, False
    for signum in HANDLED:
        signal.signal(signum, _handler)


def installed() -> bool:
    """Whether `install` put the handler in place (and nothing replaced it since)."""
    return all(signal.getsignal(signum) is _handler for signum in HANDLED)


def release() -> None:
    """End the held state `install` began; a signal noted meanwhile is raised now."""
    global _holds
    _holds = max(_holds - 1, 0)
    if not _holds:
        check()


def check() -> None:
    """Raise `KeyboardInterrupt` if a signal was noted (also inside `held()`)."""
    global _pending
    if _pending is not None:
        signum, _pending = _pending, None
        _interrupt(signum)


@contextlib.contextmanager
def held() -> Iterator[None]:
    """A block that a signal does not cut: one noted inside is raised when the block ends."""
    global _holds
    _holds += 1
    try:
        yield
    finally:
        _holds -= 1
    if not _holds:
        check()
