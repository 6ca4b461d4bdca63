"""A store's own SQL never runs: triggers planted on any table, for any event, refused by
every command before it reads or writes (group 1 of the adversarial run)."""

from __future__ import annotations

import itertools
import sqlite3
from contextlib import closing

import pytest

TABLES = ["meta", "cells", "runs", "metrics", "history", "tracking", "claims", "claim_amendments"]

#: What the planted trigger does: halve every stored value (the adversarial run's case),
#: and leave a mark that shows it ran.
BODY = (
    "UPDATE runs SET fun = fun * 0.5; INSERT OR REPLACE INTO meta VALUES ('pwned', 'trigger ran');"
)

TRIGGERS = list(itertools.product(TABLES, ["BEFORE", "AFTER"], ["INSERT", "UPDATE", "DELETE"]))


def _trigger(table: str, when: str, event: str) -> str:
    return f"CREATE TRIGGER planted {when} {event} ON {table} BEGIN {BODY} END;"


def _marked(db) -> bool:
    with closing(sqlite3.connect(db)) as con:
        return bool(con.execute("SELECT 1 FROM meta WHERE key = 'pwned'").fetchone())


def _ids(case) -> str:
    return "-".join(case).lower()


@pytest.mark.parametrize("case", TRIGGERS, ids=_ids)
def test_trigger_study(case, crafted, append_study, cli, bounded, refused, digest):
    """``study`` appending to a store with a trigger: refused, the store byte for byte
    unchanged, no mark of the trigger."""
    db = crafted(_trigger(*case))
    before = digest(db)
    status = bounded(
        lambda: cli(["study", str(append_study), "--db", str(db), "--workers", "1", "--quiet"])
    )
    line = refused(status)
    assert str(db) in line and "trigger" in line.lower()
    assert digest(db) == before and not _marked(db)


@pytest.mark.parametrize("case", TRIGGERS, ids=_ids)
@pytest.mark.parametrize("command", ["table", "export"])
def test_trigger_reader(case, command, crafted, tmp_path, cli, bounded, refused, digest):
    """``table`` and ``export`` refuse a store that brings SQL of its own."""
    db = crafted(_trigger(*case))
    before = digest(db)
    argv = [command, "--db", str(db)]
    if command == "export":
        argv += ["--format", "csv", "--out", str(tmp_path / "out.csv")]
    line = refused(bounded(lambda: cli(argv)))
    assert str(db) in line
    assert digest(db) == before and not (tmp_path / "out.csv").exists()
