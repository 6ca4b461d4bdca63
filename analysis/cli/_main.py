"""The ``swarmpath`` command's parser and its run (see :mod:`analysis.cli`)."""

from __future__ import annotations

import argparse
import logging
import os
import sys
import warnings
from collections.abc import Callable, Sequence

from planners import InputError, add_solver_path

from . import _optimize, _paths, _results, _scenarios, _solvers, _studies
from ._entry import INTERRUPTED_STATUS, Interrupts, interrupted_line
from ._options import Parser, one_line

__all__ = ["main", "build_parser"]

#: Exit status after output went into a closed pipe (128 + SIGPIPE, as a shell reports a
#: program that the signal ended).
BROKEN_PIPE_STATUS = 141


def _version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("swarmpath")
    except PackageNotFoundError:  # run from a source tree that is not installed
        return "unknown (not installed)"


def build_parser() -> argparse.ArgumentParser:
    """The ``swarmpath`` argument parser with all its subcommands.

    Returns
    -------
    argparse.ArgumentParser
        Each leaf parser sets ``run`` (the command, ``args -> exit status``) and ``prog``
        (its name in error messages).
    """
    parser = Parser(
        prog="swarmpath",
        description="Particle swarm optimisation (PSO, VPSO) for multi-robot path planning.",
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {_version()}")
    parser.add_argument(
        "-v",
        "--verbose",
        action="count",
        default=0,
        help="show the library's progress messages (-v) and debugging details (-vv)",
    )
    parser.add_argument(
        "--solver-path",
        action="append",
        default=[],
        metavar="DIR",
        help="also import package.module:Name solvers from DIR (repeatable; the current "
        "directory is not searched unless named: --solver-path .)",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=Parser)
    sub.required = True
    for group in (_optimize, _paths, _scenarios, _solvers, _studies, _results):
        group.add_commands(sub)
    return parser


def _silence_stdout() -> None:
    """Point stdout at the null device, so that the interpreter's last flush of a closed
    pipe raises nothing (the recipe of the Python documentation, signal module, on
    SIGPIPE)."""
    try:
        fd = sys.stdout.fileno()
    except (AttributeError, OSError, ValueError):  # replaced by an object without a file
        return
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, fd)
    finally:
        os.close(devnull)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``swarmpath`` console script.

    Parameters
    ----------
    argv : sequence of str, optional
        The arguments (default: ``sys.argv[1:]``).

    Returns
    -------
    int
        The exit status: 0 on success; 2 for bad input, a file that cannot be read or
        written, or a problem too big for the memory (one line on stderr); 130 when
        interrupted; 141 when stdout was closed (a pipe into ``head``). Argparse errors,
        ``--help`` and ``--version`` exit through :class:`SystemExit` as usual. Python
        warnings (numpy's RuntimeWarning) are not shown, except as log records with
        ``-v``.
    """
    with warnings.catch_warnings():
        # A numpy RuntimeWarning (an overflow in a fitness) is not a message for the user
        # of a command: warnings are shown, as log records, only with -v.
        warnings.simplefilter("ignore")
        return _main(argv)


def _main(argv: Sequence[str] | None) -> int:
    prog = "swarmpath"
    try:
        parser = build_parser()
        try:
            args, extras = parser.parse_known_args(argv)
        except SystemExit:
            sys.stdout.flush()  # --help into a closed pipe fails here, not at exit
            raise
        prog = args.prog
        if extras:  # named by the subcommand that refused them, not by "swarmpath"
            parser.exit(2, f"{prog}: error: unrecognized arguments: {one_line(' '.join(extras))}\n")
        logging.basicConfig(
            level={0: logging.WARNING, 1: logging.INFO}.get(args.verbose, logging.DEBUG),
            format="%(levelname)s %(name)s: %(message)s",
        )
        if args.verbose:
            warnings.simplefilter("default")
            logging.captureWarnings(True)
        add_solver_path(*args.solver_path)
        run: Callable[[argparse.Namespace], int] = args.run
        status = run(args)
        sys.stdout.flush()
        return status
    except KeyboardInterrupt:
        print(interrupted_line(prog), file=sys.stderr)
        return INTERRUPTED_STATUS
    except Exception as exc:
        if Interrupts.any_tripped():  # an interrupt a library turned into another error
            print(interrupted_line(prog), file=sys.stderr)
            return INTERRUPTED_STATUS
        status = _failure(prog, exc)
        if status is None:
            raise
        return status
    finally:
        logging.captureWarnings(False)


def _failure(prog: str, exc: Exception) -> int | None:
    """The exit status of a command that failed with ``exc``, its one line printed; None
    for an error that is not the user's to fix (raised again: a bug)."""
    if isinstance(exc, InputError):
        print(f"{prog}: error: {one_line(exc)}", file=sys.stderr)
        return 2
    if isinstance(exc, BrokenPipeError):
        _silence_stdout()
        return BROKEN_PIPE_STATUS
    if isinstance(exc, RecursionError):  # a file nested too deeply for the parser (TOML, JSON)
        logging.getLogger(__name__).debug("%s failed", prog, exc_info=exc)
        print(f"{prog}: error: input nested too deeply to read", file=sys.stderr)
        return 2
    if isinstance(exc, MemoryError):  # a problem too big for this machine (particles x dim)
        print(f"{prog}: error: out of memory: {one_line(exc) or 'MemoryError'}", file=sys.stderr)
        return 2
    if isinstance(exc, OSError):  # a file that could not be written (a full disk, read-only)
        logging.getLogger(__name__).debug("%s failed", prog, exc_info=exc)
        where = f"{exc.filename}: " if exc.filename else ""
        print(f"{prog}: error: {one_line(f'{where}{exc.strerror or exc}')}", file=sys.stderr)
        return 2
    return None
