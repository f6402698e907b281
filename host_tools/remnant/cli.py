"""The ``remnant`` command line: one sub-command per module in :mod:`remnant.commands`.

Each command module defines ``NAME`` (the sub-command), ``HELP`` (one line), ``add_arguments(parser)``
and ``run(args) -> int``; optionally ``EPILOG`` (text after the options in ``--help``). Adding a module to ``remnant/commands/`` adds the command; nothing else
changes (modules whose name starts with ``_`` are helpers, not commands).
"""
from __future__ import annotations

import argparse
import importlib
import pkgutil
import sys

from remnant import commands as _commands


def command_modules() -> list[str]:
    """Names of the sub-command modules, sorted."""
    return sorted(m.name for m in pkgutil.iter_modules(_commands.__path__) if not m.name.startswith("_"))


class CliError(Exception):
    """An error for the user: printed as ``remnant: error: ...`` with exit code 2, no traceback."""

    exit_code = 2


class CliFailure(CliError):
    """A runtime failure (the request was valid, carrying it out failed): exit code 1."""

    exit_code = 1


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="remnant", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name in command_modules():
        mod = importlib.import_module(f"remnant.commands.{name}")
        p = sub.add_parser(mod.NAME, help=mod.HELP, description=mod.HELP,
                           epilog=getattr(mod, "EPILOG", None),
                           formatter_class=argparse.RawDescriptionHelpFormatter)
        mod.add_arguments(p)
        p.set_defaults(_run=mod.run)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return int(args._run(args) or 0)
    except CliError as exc:
        print(f"remnant: error: {exc}", file=sys.stderr)
        return exc.exit_code
    except KeyboardInterrupt:
        return 130


if __name__ == "__main__":
    sys.exit(main())
