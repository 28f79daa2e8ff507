"""The ``predictor`` command: train, evaluate and predict motion codes from videos."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence


class UsageError(Exception):
    """A user error: printed as one line, exit status 2."""


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # type: ignore[override]
        raise UsageError(f"{self.prog}: {message}")


def build_parser() -> argparse.ArgumentParser:
    """The command's parser; each subcommand sets ``func``."""
    p = _Parser(prog="predictor", description=__doc__.splitlines()[0])
    p.add_subparsers(dest="command", required=True, parser_class=_Parser)
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command; return its exit status."""
    try:
        args = build_parser().parse_args(argv)
        return int(args.func(args) or 0)
    except (UsageError, FileNotFoundError, ValueError) as err:
        print(
            str(err) if isinstance(err, UsageError) else f"predictor: error: {err}", file=sys.stderr
        )
        return 2


if __name__ == "__main__":
    raise SystemExit(main())
