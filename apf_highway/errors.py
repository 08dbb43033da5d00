"""Errors the CLI turns into exit codes: `UsageError` -> 2 (bad input), anything else -> 1
(`RunError` with its one line as it is, others with their type's name)."""


class UsageError(ValueError):
    """Bad input from the user: an unknown name, an invalid value, an unreadable file.

    The message is one line that names the bad value and what is allowed.
    """


class RunError(RuntimeError):
    """A failure that is not the user's input: a store locked by another process, a read-only
    disk, a cluster that does not answer. The message is one line that names the cause."""
