"""Writing what a command produces: files (one-line errors) and wrapped text columns."""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import textwrap
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import Any

from planners import InputError

from ._options import one_line

__all__ = ["write_text", "write_json", "save_figure", "wrap"]


def write_text(path: Path, text: str) -> None:
    """Write ``text`` to ``path``, whole or not at all; a failure is one line
    (:class:`InputError`)."""
    with _whole(path) as target:
        target.write_text(text)


def write_json(path: Path, payload: dict[str, Any]) -> None:
    """Write ``payload`` as indented JSON (no NaN or infinity) to ``path``."""
    write_text(path, json.dumps(payload, indent=2, allow_nan=False) + "\n")


def save_figure(ax: Any, path: Path, *, dpi: int = 130) -> None:
    """Save the figure of the axes ``ax`` to ``path`` (no GUI backend needed)."""
    from matplotlib import rcParams
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    fig = ax.figure
    FigureCanvasAgg(fig)
    with _whole(path) as target:  # the format from the name asked for, not the part file's
        fig.savefig(target, dpi=dpi, format=Path(path).suffix[1:] or rcParams["savefig.format"])


@contextlib.contextmanager
def _whole(path: Path) -> Iterator[Path]:
    """Where to write ``path`` so that it appears whole or not at all: a file beside it,
    renamed onto it when the block ends (an interrupt, an error: removed, ``path``
    untouched). A path that exists and is not a regular file (``/dev/stdout``) is
    written directly. An OSError is one line (:class:`InputError`)."""
    path = Path(path)
    direct = path.exists() and not path.is_file()
    target = path if direct else path.with_name(f".{path.name}.partial")
    try:
        yield target
        if not direct:
            os.replace(target, path)
    except OSError as exc:
        raise InputError(f"cannot write {path}: {exc.strerror or exc}") from None
    finally:
        if not direct:
            target.unlink(missing_ok=True)


def wrap(rows: Iterable[tuple[str, str]], *, indent: int, width: int | None = None) -> list[str]:
    """Lines of ``(left, text)`` rows, ``text`` wrapped in a column starting at ``indent``
    (the terminal's width, at least 40 characters for the text)."""
    total = width or shutil.get_terminal_size((100, 24)).columns
    room = max(40, total - indent - 1)
    lines = []
    for left, text in rows:
        parts = textwrap.wrap(one_line(text), room, break_on_hyphens=False) or [""]
        lines.append(f"{left:<{indent}}{parts[0]}".rstrip())
        lines.extend(" " * indent + part for part in parts[1:])
    return lines
