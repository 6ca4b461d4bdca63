"""swarmpath report --quick: every file it links exists, each claim has a verdict, it resumes."""

from __future__ import annotations

import re
import sqlite3

from analysis._report import build_report
from analysis.cli import main


def _rowids(db):
    with sqlite3.connect(db) as con:
        return con.execute("SELECT rowid, problem, solver, run, fun FROM runs").fetchall()


def test_quick_report_then_resume(tmp_path, capsys):
    out = tmp_path / "rep"
    assert main(["report", "--quick", "--out", str(out), "--quiet", "--workers", "1"]) == 0
    printed = capsys.readouterr().out
    assert "runs computed" in printed
    text = (out / "README.md").read_text()
    for link in re.findall(r"!\[[^\]]*\]\(([^)]+)\)", text):
        assert (out / link).stat().st_size > 5_000, link
    for name in re.findall(r"`([a-z_]+\.csv)`", text):
        assert (out / name).exists(), name
    for csv in ("functions_summary.csv", "functions_comparison.csv", "paths_summary.csv"):
        assert (out / csv).exists()
    assert (out / "tracking.csv").exists()
    claims = text.split("## Claims")[1].split("\n## ")[0]
    rows = [ln for ln in claims.splitlines() if ln.startswith("| ") and "---" not in ln][1:]
    assert len(rows) == 4
    for row in rows:
        assert re.search(r"\*\*(supported|not supported|mixed)\*\*", row), row
    assert "configuration hash" in text and "numpy" in text and "master seed 2026" in text

    before = {db.name: _rowids(db) for db in out.glob("*.db")}
    again = build_report(out, quick=True, workers=1, progress=False)
    assert all(ran == 0 and skipped > 0 for _, ran, skipped in again.studies)
    assert {db.name: _rowids(db) for db in out.glob("*.db")} == before
