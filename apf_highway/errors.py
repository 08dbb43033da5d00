"""Errors the CLI turns into exit codes: `UsageError` -> 2 (bad input), anything else -> 1."""


class UsageError(ValueError):
    """Bad input from the user: an unknown name, an invalid value, an unreadable file.

    The message is one line that names the bad value and what is allowed.
    """
