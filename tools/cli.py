"""Entry point of the ``chutewind`` command.

Each subcommand lives in ``tools/cmd_<name>.py`` and exposes two functions::

    def register(sub: argparse._SubParsersAction) -> argparse.ArgumentParser
    def run(args: argparse.Namespace) -> int

``register`` adds the subparser (name, help, arguments); ``run`` does the work and returns the
exit code. Science lives in the packages, not here. User mistakes raise one of the packages'
``ValueError`` families (or ``tools.errors.UsageError``); :func:`main` prints them as one line
and exits 2. No traceback reaches a user unless ``CHUTEWIND_DEBUG=1`` is set.
"""

from __future__ import annotations

import argparse
import gc
import importlib
import importlib.util
import os
import sys
from collections.abc import Sequence

#: Subcommands in the order ``--help`` lists them.
COMMANDS: tuple[str, ...] = (
    "fly",
    "design",
    "study",
    "sonde",
    "ground",
    "replay",
    "convert",
    "hub",
    "review",
    "carp",
)


class OneLineParser(argparse.ArgumentParser):
    """An ArgumentParser whose errors are one line (``prog: error: msg``) and exit 2."""

    def error(self, message: str) -> None:  # type: ignore[override]
        self.exit(2, f"{self.prog}: error: {message}\n")


def build_parser() -> tuple[OneLineParser, dict[str, object], dict[str, OneLineParser]]:
    """Build the top-level parser; returns it, the subcommand modules by name and their
    parsers by name."""
    parser = OneLineParser(
        prog="chutewind",
        description="Scale-model parachute GPS wind sonde: emulator, ground station, CARP.",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    modules: dict[str, object] = {}
    parsers: dict[str, OneLineParser] = {}
    for name in COMMANDS:
        modname = f"tools.cmd_{name}"
        if importlib.util.find_spec(modname) is None:
            continue
        module = importlib.import_module(modname)
        parsers[name] = module.register(sub)
        modules[name] = module
    return parser, modules, parsers


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the process exit code."""
    parser, modules, parsers = build_parser()
    args, extra = parser.parse_known_args(argv)
    if not args.command:
        if extra:
            parser.error(f"unrecognized arguments: {' '.join(extra)}")
        parser.print_help(sys.stderr)
        return 2
    if extra:  # said by the subcommand's parser, so that the line names the command
        parsers[args.command].error(f"unrecognized arguments: {' '.join(extra)}")
    prog = f"chutewind {args.command}"
    debug = os.environ.get("CHUTEWIND_DEBUG") == "1"
    try:
        from tools.errors import user_error_types

        user_errors = user_error_types()
    except ImportError as exc:  # a broken install, not a user mistake
        print(f"{prog}: error: broken installation: {exc}", file=sys.stderr)
        return 1
    try:
        return int(modules[args.command].run(args) or 0)
    except KeyboardInterrupt:
        print(f"{prog}: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        return 0
    except user_errors as exc:
        if debug:
            raise
        print(f"{prog}: error: {_one_line(exc)}", file=sys.stderr)
        return 2
    except Exception as exc:  # noqa: BLE001 - last line of defence for the user
        if debug:
            raise
        print(
            f"{prog}: internal error: {type(exc).__name__}: {_one_line(exc)} "
            "(set CHUTEWIND_DEBUG=1 for a traceback)",
            file=sys.stderr,
        )
        return 1


def _one_line(exc: BaseException) -> str:
    if isinstance(exc, OSError) and exc.filename is not None and exc.strerror:
        return f"{exc.strerror}: {exc.filename}"
    text = str(exc) or type(exc).__name__
    return " ".join(text.split())


def entry() -> int:
    """The ``chutewind`` program (console script and ``python -m tools.cli``): :func:`main`,
    then the process ends. Before it does, everything the run left is moved out of the
    cyclic garbage collector's sight (``gc.freeze``): its last pass at exit would walk the
    whole history a station held - 0.2 s after a 25,000 ft flight, measured - only to free
    memory the operating system takes back anyway. Every file is closed by then (products,
    raw log and recording are closed explicitly). Tests call :func:`main`, not this."""
    rc = main()
    gc.freeze()
    return rc


if __name__ == "__main__":
    sys.exit(entry())
