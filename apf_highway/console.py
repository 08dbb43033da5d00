"""The `apf-highway` console script: the signal handler first, then the CLI's imports.

A Ctrl-C or SIGTERM that arrives while the CLI is still importing is held and raised inside
`cli.main`'s own handling (exit 130, no traceback), see `signals`.
"""

from apf_highway import signals

signals.install()


def main() -> int:
    """Import the CLI and run it (`cli.main`). Interrupted (exit 130), the process ends at once
    (`os._exit`, streams flushed): the interpreter's own finalization can abort (SIGABRT) after
    an interrupt cut an extension module's import short."""
    import os
    import sys

    from apf_highway.cli import main as cli_main

    code = cli_main()
    if code == 130:
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(130)
    return code
