"""What every command shares: the parser and help formatter, the option types and the
solver option group (writing outputs: :mod:`._output`).

The option types raise :class:`argparse.ArgumentTypeError` with a short reason; argparse
then prints ``swarmpath CMD: error: argument --OPT: REASON`` on one line and exits with
status 2. The library's own checks (:class:`planners.InputError`) are left to the library:
the solver options are only parsed here (an integer, a finite number) and their ranges are
checked by :func:`planners.make_solver`, so the limits are written once, in the solver.
"""

from __future__ import annotations

import argparse
import inspect
import math
import os
import re
import textwrap
import tomllib
import weakref
from collections.abc import Callable
from pathlib import Path
from typing import Any, NoReturn

from planners.validation import shown

from ..harness import MAX_WORKERS as _LIBRARY_MAX_WORKERS

__all__ = [
    "Parser",
    "HelpFormatter",
    "SEED_MAX",
    "MAX_WORKERS",
    "set_default_text",
    "show_value",
    "integer",
    "positive_int",
    "nonneg_int",
    "seed_int",
    "finite",
    "nonneg",
    "positive_float",
    "inertia",
    "value_range",
    "key_value",
    "output_path",
    "figure_path",
    "gif_path",
    "one_line",
]

#: Largest seed accepted on the command line: the seeds the library draws itself
#: (:func:`planners.resolve_rng`) are 128-bit integers.
SEED_MAX = 2**128 - 1
#: Largest number of local worker processes: the library's limit (a process pool starts its
#: processes at once: ``--workers 10**6`` would exhaust the machine).
MAX_WORKERS = _LIBRARY_MAX_WORKERS

#: Action -> the callable that says its default in help (see set_default_text).
_DEFAULT_TEXTS: weakref.WeakKeyDictionary[argparse.Action, Callable[[], str]] = (
    weakref.WeakKeyDictionary()
)


def one_line(text: object) -> str:
    """``text`` with every run of whitespace, newlines included, made one space."""
    return " ".join(str(text).split())


_NEGATIVE_NUMBER = re.compile(
    r"^-(\d[\d_]*\.?\d*|\.\d+)([eE][+-]?\d+)?$|^-(inf|infinity|nan)$", re.IGNORECASE
)


class Parser(argparse.ArgumentParser):
    """An ArgumentParser whose errors are one line, ``swarmpath CMD: error: ...``, and whose
    help shows every default (:class:`HelpFormatter`)."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        kwargs.setdefault("formatter_class", HelpFormatter)
        super().__init__(*args, **kwargs)
        # A value that starts like a negative number (-1, -.5, -1e5, -inf, -nan) is a value,
        # not an option: its type then says what is wrong with it (argparse alone knows
        # only -1 and -.5 and says "expected one argument", without the value). No option
        # of swarmpath looks like a number.
        self._negative_number_matcher = _NEGATIVE_NUMBER

    def error(self, message: str) -> NoReturn:
        """Print ``PROG: error: MESSAGE`` on one line of stderr and exit with status 2."""
        self.exit(2, f"{self.prog}: error: {one_line(message)}\n")


class HelpFormatter(argparse.HelpFormatter):
    """Help that shows each option's default, or ``(required)``, after its text.

    The default shown is the action's own default, or, for an option whose default is
    the library's (a solver parameter, a tracking setting), what
    :func:`set_default_text` attached to it, computed only when help is shown. Lines
    break at spaces only, never inside a word such as ``--reset-range``.
    """

    def _get_help_string(self, action: argparse.Action) -> str | None:
        text = action.help
        if text is None or text == argparse.SUPPRESS:
            return text
        note = _help_note(action)
        return f"{text} ({note.replace('%', '%%')})" if note else text

    def _split_lines(self, text: str, width: int) -> list[str]:
        return textwrap.wrap(one_line(text), width, break_on_hyphens=False, break_long_words=False)

    def _fill_text(self, text: str, width: int, indent: str) -> str:
        return "\n".join(
            textwrap.wrap(
                one_line(text),
                width,
                initial_indent=indent,
                subsequent_indent=indent,
                break_on_hyphens=False,
                break_long_words=False,
            )
        )


def _help_note(action: argparse.Action) -> str | None:
    """``required``, ``default: X`` or None (flags, and options without a default)."""
    if action.required and action.option_strings:
        return "required"
    lazy = _DEFAULT_TEXTS.get(action)
    if lazy is not None:
        return f"default: {lazy()}"
    if action.nargs == 0 or action.default is None or action.default == argparse.SUPPRESS:
        return None  # a flag is off by default; None means "not given"
    if "default:" in (action.help or ""):
        return None  # the help says it in its own words
    return f"default: {show_value(action.default)}"


def set_default_text(action: argparse.Action, text: Callable[[], str]) -> argparse.Action:
    """Show ``text()`` as the default of ``action`` in help (called only when help is
    shown, so the library is asked only then). Returns ``action``."""
    _DEFAULT_TEXTS[action] = text
    return action


def show_value(value: Any) -> str:
    """A default as it would be typed on the command line (``0.9:0.4`` for a pair)."""
    if value is inspect.Parameter.empty:
        return "required"
    if value is None:
        return "none"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        short = f"{value:g}"
        return short if float(short) == value else repr(value)
    if isinstance(value, tuple | list):
        if value and all(isinstance(v, int | float) and not isinstance(v, bool) for v in value):
            return ":".join(show_value(v) for v in value)
        return "[" + ", ".join(show_value(v) for v in value) + "]"
    return str(value)


# -- option types --------------------------------------------------------------------
def _fail(message: str) -> NoReturn:
    raise argparse.ArgumentTypeError(message)


def integer(minimum: int | None = None, maximum: int | None = None) -> Callable[[str], int]:
    """An argparse type: an integer within ``[minimum, maximum]`` (either may be None).

    Any size parses without an ``OverflowError``; where the library has the limit (a
    solver's ``particles``, a benchmark's ``dim``), leave ``maximum`` None and let the
    library's check report it.
    """

    def parse(text: str) -> int:
        stripped = text.strip()
        try:
            value = int(stripped)
        except ValueError:
            if re.fullmatch(r"[+-]?\d[\d_]*", stripped):
                _fail(f"integer out of range, got {shown(text)}")  # beyond 4300 digits
            _fail(f"expected an integer, got {shown(text)}")
        if minimum is not None and value < minimum:
            _fail(f"must be >= {minimum}, got {shown(value)}")
        if maximum is not None and value > maximum:
            _fail(f"must be <= {maximum}, got {shown(value)}")
        return value

    parse.__name__ = "integer"
    return parse


positive_int = integer(1)
nonneg_int = integer(0)
seed_int = integer(0, SEED_MAX)


def finite(text: str) -> float:
    """An argparse type: a finite number."""
    try:
        value = float(text)
    except ValueError:
        _fail(f"expected a number, got {shown(text)}")
    if not math.isfinite(value):
        _fail(f"must be finite, got {shown(text)}")
    return value


def nonneg(text: str) -> float:
    """An argparse type: a finite number ``>= 0``."""
    value = finite(text)
    if value < 0:
        _fail(f"must be >= 0, got {shown(text)}")
    return value


def probability(maximum: float) -> Callable[[str], float]:
    """An argparse type: a number in ``(0, maximum]`` (a significance level)."""

    def parse(text: str) -> float:
        value = finite(text)
        if not 0 < value <= maximum:
            _fail(f"must be > 0 and <= {maximum}, got {shown(text)}")
        return value

    parse.__name__ = "probability"
    return parse


def positive_float(text: str) -> float:
    """An argparse type: a finite number ``> 0``."""
    value = finite(text)
    if value <= 0:
        _fail(f"must be > 0, got {shown(text)}")
    return value


def inertia(text: str) -> float | tuple[float, float]:
    """``0.7`` (a constant inertia weight) or ``0.9:0.4`` (a linear schedule)."""
    parts = text.split(":")
    if len(parts) > 2:
        _fail(f"expected W or START:END, got {shown(text)}")
    values = tuple(nonneg(p) for p in parts)
    return values[0] if len(values) == 1 else values


def value_range(text: str) -> tuple[float, float]:
    """``LOW:HIGH``, two finite numbers ``0 <= LOW <= HIGH``."""
    parts = text.split(":")
    if len(parts) != 2:
        _fail(f"expected LOW:HIGH, got {shown(text)}")
    lo, hi = (nonneg(p) for p in parts)
    if lo > hi:
        _fail(f"LOW must be <= HIGH, got {shown(text)}")
    return lo, hi


# Keywords that name something other than a solver parameter where the parameters go
# (make_solver(name, **params), plan(scenario, solver, seed=, fitness=, **params)).
_NOT_PARAMETERS = {
    "name": "the solver is chosen with --solver",
    "solver": "the solver is chosen with --solver",
    "seed": "use --seed",
    "fitness": "use --fitness",
    "scenario": "give the SCENARIO argument",
}
_BARE_WORD = re.compile(r"[A-Za-z_][\w.+-]*")


def key_value(text: str) -> tuple[str, Any]:
    """``KEY=VALUE`` with VALUE in TOML syntax (``3``, ``0.5``, ``true``, ``[0.9, 0.4]``,
    ``"text"``; a bare word is taken as a string). Lists become tuples; NaN and infinities
    are refused, also inside lists and tables."""
    key, sep, value = text.partition("=")
    key, value = key.strip(), value.strip()
    if not sep or not key.isidentifier():
        _fail(f"expected KEY=VALUE, got {shown(text)}")
    if key in _NOT_PARAMETERS:
        _fail(f"{key} is not a solver parameter ({_NOT_PARAMETERS[key]})")
    if not value:
        _fail(f'{key}: missing VALUE (TOML syntax: 3, 0.5, true, [0.9, 0.4], "text")')
    try:
        data = tomllib.loads(f"v = {value}")
    except tomllib.TOMLDecodeError:
        if not _BARE_WORD.fullmatch(value):
            _fail(f"{key}: VALUE must be in TOML syntax, got {shown(value)}")
        data = {"v": value}
    except ValueError:  # an integer of more digits than Python converts (4300)
        _fail(f"{key}: VALUE is a number with too many digits, got {shown(value)}")
    if set(data) != {"v"}:  # a value with a newline and another key in it
        _fail(f"{key}: VALUE must be one TOML value, got {shown(value)}")
    return key, _plain(data["v"], key)


def _plain(value: Any, key: str) -> Any:
    """``value`` with lists as tuples, checked finite everywhere."""
    if isinstance(value, float) and not math.isfinite(value):
        _fail(f"{key} must be finite, got {value}")
    if isinstance(value, list):
        return tuple(_plain(v, key) for v in value)
    if isinstance(value, dict):
        return {k: _plain(v, key) for k, v in value.items()}
    return value


def _name_limits(parent: Path) -> tuple[int, int]:
    """The file-system limits on a file name and a whole path (bytes) under ``parent``."""
    limits = []
    for name, fallback in (("PC_NAME_MAX", 255), ("PC_PATH_MAX", 4096)):
        try:
            limits.append(int(os.pathconf(parent, name)))
        except (OSError, ValueError, AttributeError):  # no pathconf (Windows) or no limit
            limits.append(fallback)
    return limits[0], limits[1]


def output_path(text: str) -> Path:
    """An argparse type: a file that can be written, checked before any work is done (an
    existing folder, writable, a name the file system accepts)."""
    if not text:
        _fail("expected a file name, got ''")
    if "\x00" in text:
        _fail(f"a NUL byte in {shown(text)}")
    path = Path(text)
    parent = path.parent
    try:
        if not parent.is_dir():
            _fail(f"directory {shown(str(parent))} does not exist")
        name_max, path_max = _name_limits(parent)
        size = len(os.fsencode(path.name))
        if size > name_max:
            _fail(f"file name too long ({size} bytes, at most {name_max}): {shown(path.name)}")
        size = len(os.fsencode(str(path.absolute())))
        if size > path_max:
            _fail(f"path too long ({size} bytes, at most {path_max}): {shown(text)}")
        if path.is_dir():
            _fail(f"{shown(text)} is a directory")
        if not os.access(parent, os.W_OK) or (path.exists() and not os.access(path, os.W_OK)):
            _fail(f"{shown(text)} is not writable")
    except OSError as exc:
        _fail(f"{shown(text)}: {exc.strerror or exc}")
    return path


def output_dir(text: str) -> Path:
    """An argparse type: a folder (or file) to write under, never the empty name (which
    would be the working directory) nor one with a NUL byte."""
    if not text.strip():
        _fail(f"expected a folder name, got {shown(text)}")
    if "\x00" in text:
        _fail(f"a NUL byte in {shown(text)}")
    return Path(text)


def figure_path(text: str) -> Path:
    """An argparse type: a writable file whose extension matplotlib saves (png, pdf, ...)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    path = output_path(text)
    formats = FigureCanvasAgg(Figure()).get_supported_filetypes()
    suffix = path.suffix.lower().lstrip(".")
    if suffix not in formats:
        _fail(
            f"{shown(text)}: unknown figure format {suffix!r}; "
            f"use one of {', '.join(sorted(formats))}"
        )
    return path


def gif_path(text: str) -> Path:
    """An argparse type: a writable ``*.gif`` file."""
    path = output_path(text)
    if path.suffix.lower() != ".gif":
        _fail(f"{shown(text)}: the animation is a GIF, name it *.gif")
    return path
