"""What both console commands share: one-line usage errors and exit status 2 for bad input."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable, Sequence


class UsageError(Exception):
    """A user error: printed as one line, exit status 2."""


class OneLineParser(argparse.ArgumentParser):
    """argparse that reports a usage error as one line instead of a usage block."""

    def error(self, message: str) -> None:  # type: ignore[override]
        raise UsageError(f"{self.prog}: {message}")


def run_command(
    prog: str, build_parser: Callable[[], argparse.ArgumentParser], argv: Sequence[str] | None
) -> int:
    """Parse ``argv`` and run the chosen subcommand's ``func``; a bad input (a usage error, a
    ValueError such as a bad code or a corrupt file, a missing file) is one line on stderr and
    exit status 2, never a traceback."""
    try:
        args = build_parser().parse_args(argv)
        return int(args.func(args) or 0)
    except UsageError as err:
        print(str(err), file=sys.stderr)
        return 2
    except (FileNotFoundError, ValueError) as err:
        print(f"{prog}: error: {err}", file=sys.stderr)
        return 2
