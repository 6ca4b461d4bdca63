"""Claims fixed before results, on record: the store keeps each study's claims digest, when
it was fixed and the first run; a change after results is kept beside it, and the report
marks (or refuses) the verdicts judged on amended claims."""

from __future__ import annotations

import re
import shutil
import sqlite3

import numpy as np
import pandas as pd
import pytest

from analysis.harness import (
    ClaimsRecord,
    Store,
    StudyConfig,
    claims_digest,
    load_study,
    read_claims,
    read_runs,
    run_study,
)
from analysis.report import (
    ClaimSpec,
    ClaimsSection,
    ReportInputs,
    StudyData,
    StudyRun,
    claim_rows,
    judge_claims,
)
from planners import InputError

BASE = """
name = "fixed"
seed = 3
runs = {runs}
[[problems]]
function = "sphere"
dim = 3
[[solvers]]
name = "pso"
particles = 6
iterations = 10
"""
CLAIM = '[[claims]]\nid = "c"\ntext = "{text}"\nmeasure = "final-error"\n'
TIME = re.compile(r"\d{4}-\d\d-\d\dT\d\d:\d\d:\d\dZ")


def _study(tmp_path, text="b beats a.", runs=2, name="s.toml"):
    path = tmp_path / name
    path.write_text(BASE.format(runs=runs) + (CLAIM.format(text=text) if text else ""))
    return load_study(path)


def _run(cfg, db):
    return run_study(cfg, db, workers=1, progress=False)


def test_digest_and_first_run_recorded_then_kept_on_resume(tmp_path):
    db = tmp_path / "s.db"
    cfg = _study(tmp_path)
    _run(cfg, db)
    (rec,) = read_claims(db).values()
    assert (
        rec.study == "fixed" and rec.digest == claims_digest(cfg.claims) and len(rec.digest) == 64
    )
    assert TIME.fullmatch(rec.recorded_at) and TIME.fullmatch(rec.first_run_at)
    assert rec.recorded_at <= rec.first_run_at and not rec.after_results and rec.amendments == ()
    _run(_study(tmp_path, runs=3), db)  # resumed and grown, the same claims
    assert read_claims(db) == {"fixed": rec}


def test_no_claims_is_the_empty_digest(tmp_path):
    db = tmp_path / "s.db"
    _run(_study(tmp_path, text=""), db)
    assert read_claims(db)["fixed"].digest == "" and claims_digest("") == ""


def test_claims_changed_after_results_are_an_amendment_beside_the_first(tmp_path, caplog):
    db = tmp_path / "s.db"
    first = _study(tmp_path)
    _run(first, db)
    (rec,) = read_claims(db).values()
    changed = _study(tmp_path, text="b beats a by far.", name="t.toml")
    _run(changed, db)
    assert "claims changed after results existed" in caplog.text
    now = read_claims(db)["fixed"]
    assert (now.digest, now.recorded_at, now.first_run_at) == (
        rec.digest,
        rec.recorded_at,
        rec.first_run_at,
    )
    ((digest, at),) = now.amendments
    assert digest == claims_digest(changed.claims) != rec.digest and TIME.fullmatch(at)
    assert now.current == digest and now.amended_at(digest) == at
    _run(changed, db)  # the amended claims again: nothing new
    assert read_claims(db)["fixed"].amendments == now.amendments
    _run(first, db)  # back to the first claims: recorded, and they are the claims fixed
    back = read_claims(db)["fixed"]
    assert len(back.amendments) == 2 and back.amended_at(rec.digest) is None


def test_claims_changed_before_any_result_replace_the_record(tmp_path):
    db = tmp_path / "s.db"
    with Store(db) as store:
        store.record_claims("fixed", "a" * 64)
    cfg = _study(tmp_path)
    _run(cfg, db)
    rec = read_claims(db)["fixed"]
    assert rec.digest == claims_digest(cfg.claims) and rec.amendments == ()


def test_a_store_without_the_record_reads_and_gains_it_marked_late(tmp_path):
    db = tmp_path / "s.db"
    cfg = _study(tmp_path)
    _run(cfg, db)
    runs = read_runs(db)
    with sqlite3.connect(db) as con:
        con.execute("DROP TABLE claims")
        con.execute("DROP TABLE claim_amendments")
    con.close()
    old = tmp_path / "old.db"
    shutil.copy(db, old)
    assert read_claims(old) == {}
    pd.testing.assert_frame_equal(read_runs(old), runs)
    _run(cfg, old)  # a study resumed into it records the claims, after its results
    rec = read_claims(old)["fixed"]
    assert (
        rec.after_results and rec.first_run_at is None and rec.digest == claims_digest(cfg.claims)
    )


@pytest.mark.parametrize(
    ("sql", "needle"),
    [
        ("UPDATE claims SET digest = 'abc'", "column digest, row study='fixed': expected a sha256"),
        ("UPDATE claims SET digest = upper(digest)", "expected a sha256"),
        ("UPDATE claims SET recorded_at = 'yesterday'", "column recorded_at, row study='fixed'"),
        ("UPDATE claims SET first_run_at = 5", "expected a UTC time or NULL"),
        ("UPDATE claims SET after_results = 2", "column after_results, row study='fixed'"),
        ("UPDATE claims SET study = x'00'", "column study"),
        (
            "INSERT INTO claim_amendments VALUES ('fixed', 'z', '2026-01-01T00:00:00Z')",
            "table claim_amendments, column digest",
        ),  # fmt: skip
        (
            "INSERT INTO claim_amendments VALUES ('fixed', '', 'now')",
            "table claim_amendments, column amended_at",
        ),  # fmt: skip
    ],
)
def test_crafted_record_values_are_refused_in_one_line(tmp_path, sql, needle):
    db = tmp_path / "s.db"
    _run(_study(tmp_path), db)
    with sqlite3.connect(db) as con:
        con.execute(sql)
    con.close()
    for reader in (read_claims, read_runs):
        with pytest.raises(InputError, match=re.escape(needle)) as err:
            reader(db)
        assert "\n" not in str(err.value) and str(db) in str(err.value)


def test_a_hand_made_record_with_two_rows_of_one_study_is_refused(tmp_path):
    db = tmp_path / "s.db"
    _run(_study(tmp_path), db)
    with sqlite3.connect(db) as con:
        con.execute("ALTER TABLE claims RENAME TO old")
        con.execute("CREATE TABLE claims AS SELECT * FROM old UNION ALL SELECT * FROM old")
        con.execute("DROP TABLE old")
    con.close()
    # Its table is not the one we create (no key): refused by the schema check first.
    with pytest.raises(InputError, match="table .claims. is not the one swarmpath creates"):
        read_claims(db)


# ------------------------------------------------------------------ the report's side
def _paired_frames(effect: float, runs: int = 12) -> StudyData:
    """b ends at ``effect`` times a's error on three problems: a known truth."""
    rng = np.random.default_rng(1)
    rows, cells = [], []
    for inst in (1, 2, 3):
        problem = f"sphere-10d-i{inst}"
        base = rng.random(runs) + 1
        for solver, factor in (("a", 1.0), ("b", effect)):
            ident = {"kind": "function", "function": "sphere", "dim": 10, "instance": inst}
            cells.append({"problem": problem, "solver": solver, "config": {"problem": ident}})
            rows += [{"problem": problem, "solver": solver, "run": r, "status": "ok",
                      "error": base[r] * factor * (1 + 0.01 * rng.random())}
                     for r in range(runs)]  # fmt: skip
    return StudyData(runs=pd.DataFrame(rows), history=pd.DataFrame(), cells=pd.DataFrame(cells))


def _inputs(tmp_path, record: ClaimsRecord | None, claims: str) -> ReportInputs:
    spec = ClaimSpec("g", "b beats a.", "final", treatment="b", control="a")
    (fc,) = judge_claims((spec,), _paired_frames(0.5))
    cfg = StudyConfig(name="s", seed=0, runs=12, problems=(), solvers=(), claims=claims)
    run = StudyRun(cfg, tmp_path / "s.db", record=record)
    return ReportInputs(tmp_path, (run,), judged={"s": (fc,)})


def test_report_shows_the_record_and_marks_an_amended_verdict(tmp_path):
    first, later = '[{"id": "g"}]', '[{"id": "g", "text": "amended"}]'
    d1, d2 = claims_digest(first), claims_digest(later)
    t0, t1, t2 = "2026-01-01T00:00:00Z", "2026-01-01T00:05:00Z", "2026-02-01T00:00:00Z"
    fixed = ClaimsRecord("s", d1, t0, t1, False)
    inputs = _inputs(tmp_path, fixed, first)
    (row,) = claim_rows(inputs)
    assert row.verdict == "supported"  # the truth: b is twice as good
    text = ClaimsSection().render(inputs).markdown
    assert f"- `s`: claims fixed at {t0} (digest {d1[:8]}), first run at {t1}" in text
    assert "amended" not in text

    amended = ClaimsRecord("s", d1, t0, t1, False, ((d2, t2),))
    inputs = _inputs(tmp_path, amended, later)
    assert inputs.studies[0].amended and inputs.studies[0].amended_at == t2
    (row,) = claim_rows(inputs)
    assert row.verdict == f"supported (claims amended at {t2} after results existed)"
    text = ClaimsSection().render(inputs).markdown
    assert f"**supported (claims amended at {t2} after results existed)**" in text
    assert f"claims fixed at {t0} (digest {d1[:8]})" in text
    assert f"amended at {t2} (digest {d2[:8]}) after results existed" in text

    # Back to the first claims: judged as fixed, nothing marked.
    inputs = _inputs(tmp_path, ClaimsRecord("s", d1, t0, t1, False, ((d2, t2), (d1, t2))), first)
    assert not inputs.studies[0].amended and claim_rows(inputs)[0].verdict == "supported"


def test_report_shows_a_record_made_after_results(tmp_path):
    late = ClaimsRecord("s", claims_digest("[]"), "2026-01-01T00:00:00Z", None, True)
    text = ClaimsSection().render(_inputs(tmp_path, late, "[]")).markdown
    assert "claims recorded at 2026-01-01T00:00:00Z" in text and "after results existed" in text
    text = ClaimsSection().render(_inputs(tmp_path, None, "[]")).markdown
    assert "- `s`: no claims record in its store" in text


def test_a_hand_made_record_lacking_a_column_is_refused_in_one_line(tmp_path):
    db = tmp_path / "s.db"
    _run(_study(tmp_path), db)
    with sqlite3.connect(db) as con:
        con.execute("DROP TABLE claims")
        con.execute("CREATE TABLE claims (study TEXT, digest TEXT)")
    con.close()
    for reader in (read_claims, read_runs):
        with pytest.raises(InputError, match="not a readable study store") as err:
            reader(db)
        assert "\n" not in str(err.value)
