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
    assert "cells (hashes" in text and "numpy" in text and "master seed 2026" in text

    before = {db.name: _rowids(db) for db in out.glob("*.db")}
    again = build_report(out, quick=True, workers=1, progress=False)
    assert all(ran == 0 and skipped > 0 for _, ran, skipped in again.studies)
    assert {db.name: _rowids(db) for db in out.glob("*.db")} == before


def _synthetic(shift: dict[tuple[str, str], float], runs: int = 12):
    """runs/history frames where solver s on problem p ends near shift[(p, s)]."""
    import numpy as np
    import pandas as pd

    rng = np.random.default_rng(0)
    hist, rows = [], []
    for (problem, solver), level in shift.items():
        for r in range(runs):
            final = level + rng.random()
            best = final + np.linspace(10.0, 0.0, 11) * (1 + level)
            hist.append(
                pd.DataFrame(
                    {
                        "problem": problem,
                        "solver": solver,
                        "run": r,
                        "iteration": np.arange(11),
                        "nfev": 20 * np.arange(1, 12),
                        "best": best,
                    }
                )
            )
            rows.append({"problem": problem, "solver": solver, "run": r, "fun": final})
    return pd.DataFrame(rows).assign(status="ok"), pd.concat(hist, ignore_index=True)


def test_claim_verdicts_follow_the_evidence():
    from analysis._report import _function_claims

    # VPSO far better on the multimodal functions only: both claims hold.
    levels = {
        ("sphere-30d", "pso"): 1.0,
        ("sphere-30d", "vpso"): 1.0,
        ("rastrigin-30d", "pso"): 5.0,
        ("rastrigin-30d", "vpso"): 1.0,
        ("griewank-30d", "pso"): 5.0,
        ("griewank-30d", "vpso"): 1.0,
    }
    claims, _ = _function_claims(*_synthetic(levels))
    assert claims[1].verdict == "supported", claims[1]
    # VPSO better only on the unimodal function: "especially for a local minimum" fails,
    # and PSO is never significantly better, so the speed claim is not "not supported".
    levels = {k: (5.0 if k == ("sphere-30d", "pso") else 1.0) for k in levels}
    claims, _ = _function_claims(*_synthetic(levels))
    assert claims[1].verdict == "not supported", claims[1]
    assert claims[0].verdict in ("mixed", "not supported")
    # VPSO worse everywhere: the speed claim is not supported.
    levels = {k: (5.0 if k[1] == "vpso" else 1.0) for k in levels}
    claims, _ = _function_claims(*_synthetic(levels))
    assert claims[0].verdict == "not supported" and claims[1].verdict == "not supported"
