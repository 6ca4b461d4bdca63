"""The ``swarmpath`` command: thin argparse subcommands over the library.

Every subcommand parses its options, calls the library and prints. Bad input (an
:class:`planners.InputError`, or an argparse error) prints one line on stderr,
``swarmpath CMD: error: ...``, and exits with status 2, without a traceback; Ctrl-C exits
with 130 and one line wherever it lands (see ``docs/security.md``, "Ctrl-C and the
processes of a command"), and output into a closed pipe (``swarmpath scenarios list |
head -1``) ends the command quietly.

The commands live in one module per group: :mod:`._optimize` (``optimize``),
:mod:`._paths` (``plan``, ``track``), :mod:`._scenarios` (``scenarios list|generate``),
:mod:`._solvers` (``solvers``), :mod:`._studies` (``report``, ``study``, ``studies``) and
:mod:`._results` (``table``, ``plot``, ``export``: from one or more stores);
:mod:`._options` holds the option types and groups they share.
"""

# Only modules the interpreter has loaded before any code of ours runs are imported here
# (os, sys): ``python -m analysis.cli`` imports this package while the current directory
# is still first on the module search path, and a stray ``typing.py`` there would be
# imported instead of the standard one.
from __future__ import annotations

import os
import sys


def _drop_current_directory() -> None:
    """Take the current directory off the front of the module search path, where
    ``python -m`` put it, unless this package itself was found there (a source tree that
    is not installed): ``python -m analysis.cli`` then finds modules as the installed
    ``swarmpath`` command does, and a stray ``cma.py`` beside your data is never imported."""
    if sys.flags.safe_path or not sys.path:  # python -P: nothing was put there
        return
    here = os.path.realpath(os.getcwd())
    if os.path.realpath(sys.path[0] or os.curdir) != here:
        return
    package = os.path.dirname(os.path.dirname(os.path.realpath(__file__)))
    if os.path.dirname(package) != here:
        del sys.path[0]


if sys.argv[:1] == ["-m"]:  # python -m analysis.cli, while Python locates the module
    _drop_current_directory()

from ._entry import INTERRUPTED_STATUS, Interrupts, interrupted_line  # noqa: E402

__all__ = ["main", "console", "build_parser"]


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``swarmpath`` console script (see :func:`._main.main`).

    The command's modules (numpy, pandas, the solvers) are imported here, inside the
    handling of Ctrl-C: a signal during the second or so of imports exits with 130 and
    one line, as it does later, not with a ``KeyboardInterrupt`` traceback, even where a
    library turns the interrupt into another error (numpy's ``ImportError``).
    """
    with Interrupts() as interrupts:
        try:
            from ._main import main as run
        except BaseException:
            if not interrupts.tripped:
                raise
            print(interrupted_line("swarmpath"), file=sys.stderr)
            return INTERRUPTED_STATUS
        return run(argv)


def console() -> None:
    """The ``swarmpath`` console script (and ``python -m analysis.cli``): :func:`main`,
    then exit with its status.

    After Ctrl-C the process leaves at once with 130, its output flushed, without the
    interpreter's shutdown (which would end it by SIGINT, status -2, where an interrupt
    landed in an extension module's code); a Ctrl-C after the command is done does the
    same. Everything a command computed is stored by then, and every file it wrote whole.
    """
    with Interrupts(late_exit=True) as interrupts:
        status = main()
        if interrupts.tripped and status != INTERRUPTED_STATUS:
            print(interrupted_line("swarmpath"), file=sys.stderr)
            status = INTERRUPTED_STATUS
    if status == INTERRUPTED_STATUS:
        _release_pool_resources()
        for stream in (sys.stdout, sys.stderr):
            try:
                stream.flush()
            except (OSError, ValueError):  # a closed pipe: nothing more to say
                pass
        os._exit(status)
    sys.exit(status)


def _release_pool_resources() -> None:
    """What multiprocessing does at a normal exit (its stopped pool's semaphores
    released), so that its resource tracker, which shares our stderr, has no leak to
    report after the one line."""
    util = sys.modules.get("multiprocessing.util")
    if util is None:  # no process pool was started
        return
    try:
        util._exit_function()
    except Exception:  # nothing to add to the line already printed
        pass


def build_parser():  # noqa: ANN201 - argparse is not imported here (see above)
    """The ``swarmpath`` argument parser (see :func:`._main.build_parser`)."""
    from ._main import build_parser as build

    return build()
