"""Code fingerprints: which code computed a stored run, and whether today's code differs.

A fingerprint is ``VERSION/PACKAGE=DIGEST/PACKAGE=DIGEST...``: the swarmpath version and,
for each top-level package that defines the run's solver (a polished solver's base too)
and its problem kind, a digest of that package's source files. A stored run whose
fingerprint differs from today's is *stale*.

Reading a store never runs anything it names: :func:`current_fingerprint` recomputes a
stored fingerprint from the *package names written in it*, locating each package's files
with :func:`importlib.util.find_spec` (which reads the file system and imports nothing)
and hashing them. No solver is built, no module a store names is imported, so a crafted
store can at most make a reader hash some source files.
"""

from __future__ import annotations

import functools
import hashlib
import importlib.util
from importlib import metadata
from pathlib import Path
from typing import Any

from planners import Polished
from planners.validation import InputError, read_limited

__all__ = ["code_fingerprint", "current_fingerprint", "swarmpath_version"]

# A fingerprint names a few packages; anything longer is not one of ours.
_MAX_PARTS = 8
#: Largest source file hashed (bytes); a package with a larger one has no fingerprint.
MAX_SOURCE_BYTES = 1 << 24


def swarmpath_version() -> str:
    try:
        return metadata.version("swarmpath")
    except metadata.PackageNotFoundError:  # pragma: no cover - running from a checkout
        return "0+unknown"


def _source_files(top: str) -> list[Path] | None:
    """The ``.py`` files of top-level package (or module) ``top``, found without importing
    it; None when no such package is installed."""
    if not top.isidentifier():
        return None
    try:
        spec = importlib.util.find_spec(top)
    except (ImportError, ValueError):
        return None
    if spec is None:
        return None
    if spec.submodule_search_locations:
        files: list[Path] = []
        for root in spec.submodule_search_locations:
            files += sorted(Path(root).rglob("*.py"))
        return files
    if spec.origin and spec.has_location and spec.origin.endswith(".py"):
        return [Path(spec.origin)]
    return []  # a built-in or extension module: its name is all there is to hash


@functools.lru_cache(maxsize=64)
def _package_digest(top: str) -> str | None:
    """SHA-256 (12 hex digits) of the name and source of package ``top``, or None."""
    files = _source_files(top)
    if files is None:
        return None
    h = hashlib.sha256(top.encode())
    for f in files:
        try:  # a FIFO or a device named ``x.py`` is not source: no fingerprint, no hang
            h.update(read_limited(f, MAX_SOURCE_BYTES, "Python source file"))
        except InputError:
            return None
    return h.hexdigest()[:12]


def _fingerprint(packages: list[str]) -> str | None:
    parts = [swarmpath_version()]
    for top in dict.fromkeys(packages):
        digest = _package_digest(top)
        if digest is None:
            return None
        parts.append(f"{top}={digest}")
    return "/".join(parts)


def code_fingerprint(solver: Any, kind: Any) -> str:
    """The fingerprint of runs of ``solver`` on problems of ``kind`` (see the module
    docstring)."""
    # a polished solver declares its base (planners.Polished): that code computed it too
    objs = [solver, solver.base if isinstance(solver, Polished) else None, kind]
    tops = [type(o).__module__.split(".")[0] for o in objs if o is not None]
    return _fingerprint(tops) or swarmpath_version()


@functools.lru_cache(maxsize=256)
def current_fingerprint(stored: str) -> str | None:
    """Today's fingerprint for the packages that ``stored`` names, or None when it cannot
    tell (a fingerprint of another format, or a package no longer installed).

    Compare it with ``stored``: different means the run is stale.
    """
    if not isinstance(stored, str):
        return None
    _, *parts = stored.split("/")
    if not parts or len(parts) > _MAX_PARTS or not all("=" in p for p in parts):
        return None
    return _fingerprint([p.partition("=")[0] for p in parts])
