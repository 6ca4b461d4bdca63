"""swarmpath report --quick: every file it links exists, each claim has a verdict, it resumes;
and the evidence behind a function claim on synthetic stores whose truth is known."""

from __future__ import annotations

import dataclasses
import json
import re
import sqlite3

import numpy as np
import pandas as pd
import pytest

from analysis.cli import main
from analysis.harness import Serial, load_study, read_claims
from analysis.report import (
    VERDICTS,
    Calibration,
    ClaimSpec,
    build_report,
    function_claim,
    stability_range,
    tuned_vmax,
    wilson,
)

VERDICT = "|".join([*VERDICTS, "explained by step size", "step size not excluded", "not robust",
                    r"contradicted on [a-z, ]+"])  # fmt: skip


def _rows(db):
    with sqlite3.connect(db) as con:
        return con.execute("SELECT id, problem, solver, run, fun FROM runs").fetchall()


def test_quick_report(tmp_path, capsys):
    out = tmp_path / "rep"
    assert main(["report", "--quick", "--out", str(out), "--quiet", "--workers", "1"]) == 0
    printed = capsys.readouterr().out
    assert "runs computed" in printed
    text = (out / "README.md").read_text()
    for link in re.findall(r"!\[[^\]]*\]\(([^)]+)\)", text):
        assert (out / link).stat().st_size > 5_000, link
    for name in re.findall(r"`([a-z_-]+\.csv)`", text):
        assert (out / name).exists(), name
    for csv in ("paths_summary.csv", "paths_routes.csv", "tracking.csv", "claim_faster.csv"):
        assert (out / csv).exists()
    claims = text.split("## Claims")[1].split("\n## ")[0]
    rows = [ln for ln in claims.splitlines() if ln.startswith("| ") and "---" not in ln][1:]
    # the calibration's claim, functions 2, paths 1, tracking 2, paper-scenes one per planner
    assert len(rows) == 1 + 2 + 1 + 2 + 7
    assert "calibration.csv" in text and "claim_faster_functions.csv" in text
    for row in rows:
        assert re.search(rf"\*\*({VERDICT})\*\*", row), row
    assert "numpy" in text and "master seed 2026" in text and "docs/model.md" in text
    records = {db.name: read_claims(db) for db in out.glob("*.db")}
    assert len(records) == 8 and text.count("claims fixed at ") == len(records)


@pytest.fixture
def scenes_report(monkeypatch):
    """The report as its scenes section alone (the registry the command reads): it runs
    paper-scenes only."""
    import analysis.report._plan as plan

    keep = {"header", "claims", "scenes", "reproducibility"}
    monkeypatch.setattr(plan, "SECTIONS", [s for s in plan.SECTIONS if s.name in keep])


def test_quick_report_resumes_and_refuses_amended_claims(tmp_path, capsys, monkeypatch,
                                                         scenes_report):  # fmt: skip
    out = tmp_path / "rep"
    assert main(["report", "--quick", "--out", str(out), "--quiet", "--workers", "1"]) == 0
    text = (out / "README.md").read_text()
    assert [db.name for db in out.glob("*.db")] == ["paper-scenes-quick.db"]
    before = {db.name: _rows(db) for db in out.glob("*.db")}
    again = build_report(out, quick=True, executor=Serial(), progress=False)
    assert [name for name, _, _ in again.studies] == ["paper-scenes"]
    assert all(ran == 0 and skipped > 0 for _, ran, skipped in again.studies)
    # The sections say what they wrote: every figure linked and every table is among it.
    written = {f.name for f in again.files}
    assert all(f.exists() and f.parent == out for f in again.files)
    assert set(re.findall(r"!\[[^\]]*\]\(([^)]+)\)", text)) <= written
    assert {"scenes_summary.csv", "scenes_by_scene.csv"} <= written
    assert {db.name: _rows(db) for db in out.glob("*.db")} == before
    _claims_amended_after_results(out, text, capsys, monkeypatch)


def _claims_amended_after_results(out, text, capsys, monkeypatch):
    """The record shown; a claim changed after results: refused, then judged on request."""
    records = {db.name: read_claims(db) for db in out.glob("*.db")}
    assert text.count("claims fixed at ") == len(records)
    rec = records["paper-scenes-quick.db"]["paper-scenes"]
    assert f"claims fixed at {rec.recorded_at} (digest {rec.digest[:8]}), first run at" in text

    def amended(name):
        cfg = load_study(name)
        if name != "paper-scenes":
            return cfg
        claims = json.loads(cfg.claims)
        claims[0]["text"] += " (reworded)"
        return dataclasses.replace(cfg, claims=json.dumps(claims, sort_keys=True))

    monkeypatch.setattr("analysis.report._build.load_study", amended)  # the study file edited
    argv = ["report", "--quick", "--out", str(out), "--quiet", "--workers", "1"]
    capsys.readouterr()
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert len(err.splitlines()) == 1 and "claims of study paper-scenes changed after" in err
    assert "--amend-claims" in err
    assert read_claims(out / "paper-scenes-quick.db") == records["paper-scenes-quick.db"]
    assert main([*argv, "--amend-claims"]) == 0
    printed = capsys.readouterr().out
    now = read_claims(out / "paper-scenes-quick.db")["paper-scenes"]
    assert now.digest == rec.digest and len(now.amendments) == 1
    note = f"(claims amended at {now.amendments[0][1]} after results existed)"
    assert note in printed and "(reworded)" in printed
    text = (out / "README.md").read_text()
    assert f" {note}**" in text and "amended at" in text.split("Claims on record")[1]


def _store(effects: dict[str, float], problems: list[tuple[str, int]], runs: int = 12):
    """runs/history/cells frames: solver s ends near ``base * effects[s]`` on every problem."""
    rng = np.random.default_rng(0)
    rows, hist, cells = [], [], []
    for fn, inst in problems:
        name = f"{fn}-10d-i{inst}"
        base = rng.random(runs) + 1.0
        for solver, factor in effects.items():
            cells.append(
                {
                    "problem": name,
                    "solver": solver,
                    "kind": "function",
                    "config": {"problem": {"kind": "function", "function": fn, "instance": inst}},
                }
            )
            for r in range(runs):
                final = base[r] * factor * (1 + 0.05 * rng.random())
                nfev = 20 * np.arange(1, 12)
                best = final * np.geomspace(1e3, 1.0, 11)
                rows.append({"problem": name, "solver": solver, "run": r, "fun": final})
                hist.append(pd.DataFrame({"problem": name, "solver": solver, "run": r,
                                          "nfev": nfev, "best": best}))  # fmt: skip
    runs_df = pd.DataFrame(rows).assign(status="ok", f_opt=0.0)
    runs_df["error"] = runs_df["fun"]
    return runs_df, pd.concat(hist, ignore_index=True), pd.DataFrame(cells)


PROBLEMS = [(fn, i) for fn in ("sphere", "rastrigin") for i in (1, 2, 3, 4)]


def _spec(**kw):
    base = dict(
        id="c", text="t", measure="final", treatment="vpso", control="pso",
        controls=("pso-vmatch",), matched="pso-vmatch", boundaries=("reflect", "clip"),
        family=(("instances", (1, 2, 3, 4)),),
    )  # fmt: skip
    return ClaimSpec(**(base | kw))


def _effects(vpso: float, pso: float = 1.0, vmatch: float = 1.0, clip_vpso: float | None = None):
    out = {}
    for mode in ("reflect", "clip"):
        v = vpso if clip_vpso is None or mode == "reflect" else clip_vpso
        out |= {f"vpso-{mode}": v, f"pso-{mode}": pso, f"pso-vmatch-{mode}": vmatch}
    return out


def test_function_claim_on_synthetic_stores():
    # A real effect: VPSO ends 10x lower than PSO and the matched-step PSO, in both modes.
    fc = function_claim(_spec(), *_store(_effects(0.1), PROBLEMS))
    assert fc.judgement.verdict == "supported", fc.judgement.reason
    # A pure step-size effect: the matched-step PSO, equivalent by calibration, is as good.
    cal = Calibration(_spec(), pd.DataFrame(), {"reflect": 0.1, "clip": 0.1},
                      {"reflect": True, "clip": True})  # fmt: skip
    store = _store(_effects(0.1, vmatch=0.1), PROBLEMS)
    fc = function_claim(_spec(), *store, calibration=cal)
    assert fc.judgement.verdict == "explained by step size", fc.judgement.reason
    # Not shown equivalent (no calibration): the step size is not excluded, no more.
    fc = function_claim(_spec(), *store)
    assert fc.judgement.verdict == "step size not excluded", fc.judgement.reason
    # A boundary artefact: VPSO better only under clip.
    fc = function_claim(_spec(), *_store(_effects(1.0, clip_vpso=0.1), PROBLEMS))
    assert fc.judgement.verdict == "not robust", fc.judgement.reason
    # "Especially": better everywhere by the same factor is not especially on rastrigin.
    spec = _spec(family=(("functions", ("rastrigin",)),), contrast=(("functions", ("sphere",)),))
    fc = function_claim(spec, *_store(_effects(0.1), PROBLEMS))
    assert fc.judgement.verdict == "not supported"
    d, lo, hi = fc.contrast["reflect"]
    assert lo <= 0 <= hi


def test_tuning_rule_wilson_and_stability():
    rows = []
    for p in ("a", "b", "c"):
        for v, err in ((0.05, 3.0), (0.1, 1.0), (0.2, 2.0)):
            rows += [{"problem": p, "solver": f"pso-v{v}-reflect", "run": r, "status": "ok",
                      "error": err + 0.01 * r} for r in range(3)]  # fmt: skip
    assert tuned_vmax(pd.DataFrame(rows)) == {"reflect": 0.1}
    lo, hi = wilson(20, 20)
    assert 0.83 < lo < 0.84 and hi == pytest.approx(1.0)
    assert stability_range(2.0, 2.0) == (1 / 3, 0.5)
    assert stability_range(1.49445, 1.49445)[1] > 0.7298  # the constriction setting is stable
