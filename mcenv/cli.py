"""The ``mcenv`` command: the code table, explanations, and (as they land) demos and datasets.

Bad input exits with status 2 and one line on stderr, never a traceback.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from mcenv.taxonomy import InvalidMotionCode, MotionCode
from mcenv.verbs import VERB_TABLE, rows_for


class UsageError(Exception):
    """A user error: printed as one line, exit status 2."""


class _Parser(argparse.ArgumentParser):
    """argparse that reports a usage error as one line instead of a usage block."""

    def error(self, message: str) -> None:  # type: ignore[override]
        raise UsageError(f"{self.prog}: {message}")


def _cmd_codes(args: argparse.Namespace) -> int:
    print(f"{'code':<15} motions")
    for row in VERB_TABLE:
        print(f"{str(row.code):<15} {row.label}")
    return 0


def _cmd_explain(args: argparse.Namespace) -> int:
    code = MotionCode.parse(args.code)
    print(f"{code}  (components {list(code.components)})")
    print(code.describe())
    rows = rows_for(code)
    print("motions: " + ("; ".join(r.label for r in rows) if rows else "none in the paper's table"))
    return 0


def build_parser() -> argparse.ArgumentParser:
    """The command's parser; each subcommand sets ``func``."""
    p = _Parser(prog="mcenv", description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)
    s = sub.add_parser("codes", help="print the paper's table of motion codes and their motions")
    s.set_defaults(func=_cmd_codes)
    s = sub.add_parser("main", help="the main job on a small default (for now: the code table)")
    s.set_defaults(func=_cmd_codes)
    s = sub.add_parser("explain", help="explain a motion code component by component")
    s.add_argument("code", help="a code such as 101-0-01-01-0 or 101001010")
    s.set_defaults(func=_cmd_explain)
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command; return its exit status."""
    try:
        args = build_parser().parse_args(argv)
        return int(args.func(args) or 0)
    except (UsageError, InvalidMotionCode, FileNotFoundError, ValueError) as err:
        print(
            f"mcenv: error: {err}" if not isinstance(err, UsageError) else str(err), file=sys.stderr
        )
        return 2


if __name__ == "__main__":
    raise SystemExit(main())
