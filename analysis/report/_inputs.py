"""What the report's sections read: the studies it ran, each with its store, and the
settings a section quotes, read from the study file and the store (never typed in prose).

:class:`StudyData` reads a store once through the harness readers (or holds frames given
directly, for tests); :class:`ReportInputs` is everything a section may use.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Any

import pandas as pd

from planners.validation import InputError

from ..harness import (
    ClaimsRecord,
    StudyConfig,
    claims_digest,
    read_cells,
    read_history,
    read_runs,
    read_tracking,
)
from ._spec import ClaimSpec, study_claims

__all__ = ["StudyData", "StudyRun", "ReportInputs", "words", "span", "number_word", "plural"]


class StudyData:
    """One study's stored frames, each read on first use (or the frames given)."""

    def __init__(self, db: str | Path | None = None, **frames: pd.DataFrame) -> None:
        unknown = set(frames) - {"runs", "history", "cells", "flights"}
        if unknown:
            raise TypeError(f"StudyData: unknown frames {sorted(unknown)}")
        self.db = None if db is None else Path(db)
        self._frames = dict(frames)

    def _read(self, name: str, reader: Any) -> pd.DataFrame:
        if name not in self._frames:
            if self.db is None:
                raise InputError(f"StudyData: no store and no {name} frame")
            self._frames[name] = reader(self.db)
        return self._frames[name]

    @property
    def runs(self) -> pd.DataFrame:
        return self._read("runs", read_runs)

    @property
    def history(self) -> pd.DataFrame:
        return self._read("history", read_history)

    @property
    def cells(self) -> pd.DataFrame:
        return self._read("cells", read_cells)

    @property
    def flights(self) -> pd.DataFrame:
        return self._read("flights", read_tracking)

    def identities(self) -> dict[str, dict[str, Any]]:
        """Problem -> its identity in the store (the kind's options, without ``kind``)."""
        cells = self.cells.drop_duplicates("problem")
        return {
            c.problem: {k: v for k, v in c.config["problem"].items() if k != "kind"}
            for c in cells.itertuples(index=False)
        }

    def params(self, label: str) -> dict[str, Any]:
        """Every parameter of the solver ``label`` as its cells recorded them (defaults
        included); the same in every cell of a label (a study gives one solver per label)."""
        sel = self.cells[self.cells["solver"] == label]
        if sel.empty:
            raise InputError(f"report: no stored cell of solver {label!r}")
        return dict(sel.iloc[0]["config"]["solver"]["params"])


@dataclass(frozen=True)
class StudyRun:
    """A study the report ran: its configuration, store, data and what it computed."""

    config: StudyConfig
    db: Path
    ran: int = 0
    skipped: int = 0
    wall: float = 0.0
    data: StudyData = field(default=None, compare=False, repr=False)  # type: ignore[assignment]
    #: When the store says the study's claims were fixed (None: no record was read).
    record: ClaimsRecord | None = field(default=None, compare=False)

    def __post_init__(self) -> None:
        if self.data is None:
            object.__setattr__(self, "data", StudyData(self.db))

    @cached_property
    def claims(self) -> tuple[ClaimSpec, ...]:
        return study_claims(self.config)

    @property
    def amended(self) -> bool:
        """The claims judged are not the ones the store recorded as fixed first."""
        rec = self.record
        return rec is not None and claims_digest(self.config.claims) != rec.digest

    @property
    def amended_at(self) -> str | None:
        """When the claims became the ones judged, after results existed (None: they are
        the claims first fixed, or no record was read)."""
        if not self.amended:
            return None
        rec = self.record
        last = rec.amendments[-1][1] if rec.amendments else "an unrecorded time"
        return rec.amended_at(claims_digest(self.config.claims)) or last


@dataclass(frozen=True)
class ReportInputs:
    """Everything a section may read: where it writes, how the report was made, the
    studies in the order they ran, the tuned control's Vmax and the judged claims."""

    out: Path
    studies: tuple[StudyRun, ...]
    quick: bool = False
    command: str = "swarmpath report"
    started: float = 0.0
    vmax: dict[str, float] = field(default_factory=dict)
    judged: dict[str, tuple[Any, ...]] = field(default_factory=dict)  # study -> claims
    amend_claims: bool = False  # claims amended after results were judged on request

    def study(self, name: str) -> StudyRun | None:
        """The study ``name`` if the report ran it."""
        return next((s for s in self.studies if s.config.name == name), None)

    def all_judged(self) -> list[Any]:
        """Every judged claim, study by study in the order they ran."""
        return [j for s in self.studies for j in self.judged.get(s.config.name, ())]


_WORDS = "zero one two three four five six seven eight nine ten".split()


def number_word(n: int, capital: bool = False) -> str:
    """``four`` for 4 (up to ten; digits above)."""
    w = _WORDS[n] if 0 <= n < len(_WORDS) else str(n)
    return w.capitalize() if capital else w


def plural(n: int, noun: str) -> str:
    """``1 run``, ``2 runs``: a count with its noun (an ``s`` added when ``n != 1``)."""
    return f"{n} {noun}{'' if n == 1 else 's'}"


def words(items: list[str], last: str = "and") -> str:
    """``a``, ``a and b``, ``a, b and c``."""
    items = list(items)
    if len(items) < 2:
        return "".join(items)
    return f"{', '.join(items[:-1])} {last} {items[-1]}"


def span(values: list[int]) -> str:
    """``1-5`` for consecutive integers, ``1, 3`` otherwise."""
    v = sorted(set(values))
    if len(v) > 2 and v == list(range(v[0], v[-1] + 1)):
        return f"{v[0]}-{v[-1]}"
    return ", ".join(map(str, v))
