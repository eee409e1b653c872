"""One-line argument errors for the ``microflight`` subcommands.

``argparse`` prints the whole usage block before an error; a user who mistyped one option wants
the one line that says what was wrong (``microflight <command> --help`` has the usage).
"""

from __future__ import annotations

import argparse
import sys
import types


def one_line_errors(parser: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """Make ``parser`` report errors as ``<prog>: error: <message>`` on one line, exit status 2."""

    def error(self: argparse.ArgumentParser, message: str):
        sys.stderr.write(f"{self.prog}: error: {message} (see {self.prog} --help)\n")
        sys.exit(2)

    parser.error = types.MethodType(error, parser)  # type: ignore[method-assign]
    return parser
