"""The `apf-highway` console script: the signal handler first, then the CLI's imports.

A Ctrl-C or SIGTERM that arrives while the CLI is still importing is held and raised inside
`cli.main`'s own handling (exit 130, no traceback), see `signals`.
"""

from apf_highway import signals

signals.install()


def main() -> int:
    """Import the CLI and run it (`cli.main`, ended by `cli.finish`)."""
    from apf_highway.cli import finish
    from apf_highway.cli import main as cli_main

    return finish(cli_main())
