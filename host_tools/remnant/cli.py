"""The ``remnant`` command line: one sub-command per module in :mod:`remnant.commands`.

Each command module defines ``NAME`` (the sub-command), ``HELP`` (one line), ``add_arguments(parser)``
and ``run(args) -> int``; optionally ``EPILOG`` (text after the options in ``--help``). Adding a module to ``remnant/commands/`` adds the command; nothing else
changes (modules whose name starts with ``_`` are helpers, not commands).

Errors are one line on stderr (``remnant: error: ...``), never a traceback. Exit 2: the command
line itself is wrong (unknown option, a value out of range, bad syntax, an unsupported format),
found before anything is opened or sent. Exit 1: a valid request that the system could not carry
out (a missing or unwritable file, no such bus, a node that does not answer or rejects it).
Option values are checked by the argparse types of :mod:`remnant.argtypes`.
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
    """A usage error: printed as ``remnant: error: ...`` with exit code 2, no traceback."""

    exit_code = 2


class CliFailure(CliError):
    """A runtime failure (the request was valid, carrying it out failed): exit code 1."""

    exit_code = 1


def one_line(text: str) -> str:
    """``text`` on one line (a child's output or a library message may hold several)."""
    return " | ".join(ln.strip() for ln in str(text).strip().splitlines() if ln.strip())


def console(width: int = 160):
    """A rich console for a command's tables: a terminal's own width, else (a pipe, a file, a
    dumb terminal such as the VM's console) ``width`` columns, so no column is cut."""
    import os

    from rich.console import Console

    if sys.stdout.isatty() and os.environ.get("TERM", "dumb") != "dumb":
        return Console()
    return Console(width=width, height=50)


class Parser(argparse.ArgumentParser):
    """argparse whose usage errors are :class:`CliError` (one line, exit 2, printed by
    :func:`main`) instead of the usage text and ``sys.exit``."""

    def error(self, message: str) -> None:
        raise CliError(f"{message} (see {self.prog} --help)")


def version() -> str:
    from remnant import __version__
    from remnant.wire import PROTOCOL_VERSION

    return f"remnant {__version__} (CAN protocol {PROTOCOL_VERSION})"


def build_parser() -> argparse.ArgumentParser:
    parser = Parser(prog="remnant", description=__doc__.splitlines()[0])
    parser.add_argument("--version", action="version", version=version(),
                        help="print the version of remnant and of its CAN protocol, and exit")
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
    argv = sys.argv[1:] if argv is None else argv
    try:  # argtypes raise CliFailure (a file the system refuses) from inside parse_args
        if argv[:1] == ["node"]:  # every argument is the node's, even --help / --version
            from remnant.commands.node import exec_node

            exec_node(argv[1:])
        args = build_parser().parse_args(argv)
        return int(args._run(args) or 0)
    except CliError as exc:
        print(f"remnant: error: {one_line(exc)}", file=sys.stderr)
        return exc.exit_code
    except OSError as exc:  # the last resort for the system refusing something: no traceback
        where = f" ({exc.filename})" if getattr(exc, "filename", None) else ""
        print(f"remnant: error: {one_line(exc.strerror or exc)}{where}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        return 130
    except Exception as exc:  # python-can's errors (a bus gone down) are runtime failures too
        can = sys.modules.get("can")
        if can is None or not isinstance(exc, can.CanError):
            raise
        print(f"remnant: error: {one_line(exc)}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
