"""Writing what a command produces: files (one-line errors) and wrapped text columns."""

from __future__ import annotations

import json
import shutil
import textwrap
from collections.abc import Iterable
from pathlib import Path
from typing import Any

from planners import InputError

from ._options import one_line

__all__ = ["write_text", "write_json", "save_figure", "wrap"]


def write_text(path: Path, text: str) -> None:
    """Write ``text`` to ``path``; a failure is one line (:class:`InputError`)."""
    try:
        path.write_text(text)
    except OSError as exc:
        raise InputError(f"cannot write {path}: {exc.strerror or exc}") from None


def write_json(path: Path, payload: dict[str, Any]) -> None:
    """Write ``payload`` as indented JSON (no NaN or infinity) to ``path``."""
    write_text(path, json.dumps(payload, indent=2, allow_nan=False) + "\n")


def save_figure(ax: Any, path: Path, *, dpi: int = 130) -> None:
    """Save the figure of the axes ``ax`` to ``path`` (no GUI backend needed)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    fig = ax.figure
    FigureCanvasAgg(fig)
    try:
        fig.savefig(path, dpi=dpi)
    except OSError as exc:
        raise InputError(f"cannot write {path}: {exc.strerror or exc}") from None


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
