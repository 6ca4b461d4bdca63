"""A package as it was at an earlier commit, importable beside today's, for the benchmarks
that time the code before a change against the code after it in one process."""

from __future__ import annotations

import subprocess
import sys
import tarfile
from io import BytesIO
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def package_at(commit: str, package: str, where: Path) -> Path:
    """Extract ``package`` of ``commit`` (``git archive``) into ``where`` as
    ``{package}_before``, put ``where`` on ``sys.path`` and return the package's folder
    (import it, or its modules, by that name: its own imports are relative)."""
    tar = subprocess.run(
        ["git", "-C", str(ROOT), "archive", commit, package], capture_output=True, check=True
    ).stdout
    with tarfile.open(fileobj=BytesIO(tar)) as t:
        t.extractall(where, filter="data")
    folder = where / f"{package}_before"
    (where / package).rename(folder)
    sys.path.insert(0, str(where))
    return folder
