"""``swarmpath report bbob``: the COCO-style suite report from a small store, every CSV
read back by ``pandas.read_csv`` and equal to the numbers recomputed from the store; the
paper report's BBOB section says when it was not run, and the baselines section reads a
functions store."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

pytest.importorskip("ioh")

from analysis.cli import build_parser, main  # noqa: E402
from analysis.evidence import ert_table, hitting_times, suite_data, suite_ranking  # noqa: E402
from analysis.harness import load_results, load_study, run_study  # noqa: E402
from analysis.report import BaselinesSection, ReportInputs, StudyRun, SuiteSection  # noqa: E402

STUDY = """
name = "{name}"
seed = 8
runs = 2
max_nfev = 150
{problems}
[[solvers]]
name = "pso"
particles = 10
[[solvers]]
name = "random-search"
[[solvers]]
name = "de"
popsize = 4
"""


def _store(tmp_path: Path, name: str, problems: str) -> Path:
    (tmp_path / f"{name}.toml").write_text(STUDY.format(name=name, problems=problems))
    db = tmp_path / f"{name}.db"
    assert run_study(load_study(tmp_path / f"{name}.toml"), db, workers=1, progress=False).ran
    return db


@pytest.fixture(scope="module")
def bbob(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("suite")
    problems = "".join(
        f'[[problems]]\nbbob = "f{f}"\ndim = 2\ninstance = {i}\n'
        for f in (1, 7, 21)
        for i in (1, 2)
    )
    return _store(tmp, "suite", problems)


def test_report_bbob_writes_tables_that_read_back(tmp_path, bbob):
    out = tmp_path / "rep"
    assert main(["report", "bbob", "--db", str(bbob), "--out", str(out), "--bootstrap", "200"]) == 0
    text = (out / "README.md").read_text()
    csvs = sorted(p.name for p in out.glob("*.csv"))
    assert csvs == [
        "suite_ecdf.csv", "suite_ert.csv", "suite_fixed_budget.csv", "suite_ranking.csv",
        "suite_ranking_pairwise.csv",
    ]  # fmt: skip
    back = {name: pd.read_csv(out / name) for name in csvs}
    for name in csvs:
        assert name in text
    assert {"suite_ecdf.png", "suite_cd.png"} <= {p.name for p in out.glob("*.png")}
    # The ERT table is the one recomputed from the store (inf written and read as inf).
    runs, hist = suite_data(load_results([str(bbob)]))
    want = ert_table(hitting_times(runs, hist), n_boot=200).reset_index(drop=True)
    got = back["suite_ert.csv"]
    assert list(got.columns) == list(want.columns) and len(got) == 3 * 3 * 51
    for col in ("target", "ert", "ert_low", "ert_high"):
        np.testing.assert_allclose(got[col], want[col], rtol=1e-15, atol=0)
    assert np.isinf(got["ert"]).any() and np.isfinite(got["ert"]).any()
    # ECDF: one row per group, solver and budget; the groups of the three functions.
    ecdf = back["suite_ecdf.csv"]
    assert set(ecdf["group"]) == {
        "all functions", "separable", "low or moderate conditioning",
        "multimodal, weak global structure",
    }  # fmt: skip
    assert ecdf.groupby(["group", "solver"])["share"].is_monotonic_increasing.all()
    # The ranking: functions as blocks, the Nemenyi CD printed in the text and the table.
    ranking = suite_ranking(runs, hist)
    rk = back["suite_ranking.csv"]
    assert rk["n_problems"].iloc[0] == 3 and (rk["posthoc"] == "nemenyi").all()
    np.testing.assert_allclose(rk["cd"], ranking.attrs["cd"], rtol=1e-15)
    assert re.search(rf"Nemenyi CD = {ranking.attrs['cd']:.3g}", text)
    assert rk["solver"].tolist() == ranking["solver"].tolist()


def test_report_without_suite_is_the_paper_report():
    args = build_parser().parse_args(["report", "--quick"])
    assert args.run.__name__ == "_cmd_report" and args.out == Path("reports/paper")
    args = build_parser().parse_args(["report", "bbob", "--db", "a.db", "--out", "o"])
    assert args.run.__name__ == "_cmd_suite" and args.db == ["a.db"]


def test_sections(tmp_path, bbob):
    quick = ReportInputs(out=tmp_path, studies=(), quick=True)
    assert "was not run: `--quick`" in SuiteSection().render(quick).markdown
    problems = "".join(
        f'[[problems]]\nfunction = "{f}"\ndim = 2\n' for f in ("sphere", "rastrigin")
    )
    db = _store(tmp_path, "baselines-10d", problems)
    cfg = load_study(tmp_path / "baselines-10d.toml")
    r = BaselinesSection().render(ReportInputs(out=tmp_path, studies=(StudyRun(cfg, db),)))
    assert r.markdown.startswith("## Baselines on the functions")
    for f in r.files:
        assert pd.read_csv(f).shape[0] > 0
    cfg = load_study(bbob.with_suffix(".toml"))
    r = SuiteSection(study="suite").render(
        ReportInputs(out=tmp_path, studies=(StudyRun(cfg, bbob),))
    )
    assert "## BBOB (COCO style)" in r.markdown and all(f.exists() for f in r.files)
