"""Report sections render from tiny synthetic stores; what their prose quotes follows the
study files and stores; the measure registry; claims' families by identity keys."""

from __future__ import annotations

import ast
import re
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import analysis.report as report
from analysis.harness import StudyConfig, load_study
from analysis.report import (
    MEASURES,
    ClaimSpec,
    ClaimsSection,
    FunctionClaim,
    FunctionsSection,
    PairedMeasure,
    RateClaim,
    RateMeasure,
    Rendered,
    ReportInputs,
    Section,
    StabilitySection,
    StudyData,
    StudyRun,
    judge,
    judge_claims,
    parse_claims,
    register_measure,
    render_sections,
    study_claims,
    tuned_vmax,
)
from planners import InputError

REPORT = Path(report.__file__).parent


def _cells(config) -> pd.DataFrame:
    """The cells frame a store of ``config`` would hold (``read_cells``'s columns)."""
    rows = [
        {"problem": c.problem, "solver": c.solver, "hash": c.hash, "config": c.config}
        for c in config.cells()
    ]
    return pd.DataFrame(rows)


def _functions_inputs(tmp_path, **overrides) -> ReportInputs:
    cfg = load_study("paper-functions")
    for mode in ("reflect", "absorb", "clip"):
        cfg = cfg.with_solver("pso", f"pso-matched-{mode}", boundary=mode, vmax=0.1)
    cfg = cfg.with_overrides(runs=3, **overrides)
    run = StudyRun(cfg, tmp_path / "f.db", data=StudyData(cells=_cells(cfg)))
    spec = study_claims(cfg)[0]
    judged = FunctionClaim(spec, None, {}, {}, {}, None)  # the sections read its spec only
    return ReportInputs(tmp_path, (run,), judged={cfg.name: (judged,)})


def test_prose_follows_the_study_file(tmp_path):
    """Change the study's particles and iterations: the text follows, no setting typed."""
    base = _functions_inputs(tmp_path)
    text = StabilitySection().render(base).markdown
    assert "With 20 particles in 30 dimensions" in text
    assert "c1 = c2 = 2 " in text and "schedule 0.9 -> 0.4" in text
    assert "[0.25, 0.75] Vmax" in text
    changed = _functions_inputs(tmp_path, particles=7, iterations=13, c1=1.5)
    text = StabilitySection().render(changed).markdown
    assert "With 7 particles in 30 dimensions" in text and "20 particles" not in text
    assert "c1 = 1.5, c2 = 2" in text
    section = FunctionsSection()
    design = section._design(
        changed, changed.studies[0], study_claims(changed.studies[0].config)[0]
    )
    assert "3 runs per problem and solver, 7 particles, 13 iterations" in design
    assert "`pso-matched` (Vmax 0.1)" in design  # no calibration given: its parameters
    assert "(`reflect`, the default, `absorb`, `clip`)" in design
    assert "48 problems (four functions at 10-D and 30-D; instance 0 the textbook" in design


def test_render_sections_in_order_with_their_files(tmp_path):
    class Note:
        name = "note"
        studies = ()  # reads no study

        def __init__(self, text):
            self.text = text

        def render(self, inputs):
            (inputs.out / f"{self.text}.csv").write_text("x\n")
            return Rendered(f"## {self.text}\n", (inputs.out / f"{self.text}.csv",))

    sections = [Note("a"), StabilitySection(), Note("b")]  # no functions study: empty
    assert all(isinstance(s, Section) for s in sections)
    text, files = render_sections(sections, ReportInputs(tmp_path, ()))
    assert text == "## a\n\n## b\n" and files == [tmp_path / "a.csv", tmp_path / "b.csv"]


def test_no_study_setting_typed_in_the_sections_prose():
    """Settings and labels come from study files and stores: no number of particles,
    iterations, runs, splines or robots, and no control's name, in any string the
    section modules write (docstrings and the keys of their data tables aside)."""
    setting = re.compile(
        r"\b\d[\d.,]*\s+(particles|iterations|runs|splines|robots|spawn)\b|plain PSO|"
        r"\b(Six|six|Twenty|twenty) (robots|particles)\b|vpso\+ipopt|graph\+ipopt|pso-vmatch"
    )
    for path in sorted(REPORT.glob("*.py")):
        tree = ast.parse(path.read_text())
        docs = {
            id(n.body[0].value)
            for n in ast.walk(tree)
            if isinstance(n, ast.Module | ast.ClassDef | ast.FunctionDef)
            and n.body and isinstance(n.body[0], ast.Expr)
        }  # fmt: skip
        keys = {id(k) for n in ast.walk(tree) if isinstance(n, ast.Dict) for k in n.keys if k}
        defaults = {
            id(d)
            for n in ast.walk(tree)
            if isinstance(n, ast.FunctionDef | ast.AsyncFunctionDef)
            for d in [*n.args.defaults, *n.args.kw_defaults]
            if d is not None
        }
        for n in ast.walk(tree):
            if isinstance(n, ast.Constant) and isinstance(n.value, str):
                if id(n) in docs | keys | defaults or path.name in ("_paper.py", "_spec.py"):
                    continue
                assert not setting.search(n.value), (path.name, n.lineno, n.value)


def _paired_frames(effect: float, runs: int = 12):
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


def test_a_registered_measure_is_usable_from_a_claim():
    def gain(spec, runs, history):
        ok = runs[runs["status"] == "ok"]
        return ok[["problem", "solver", "run"]].assign(value=-ok["error"])

    m = register_measure(PairedMeasure("gain", "minus the final error", True, gain))
    try:
        with pytest.raises(InputError, match="already registered"):
            register_measure(m)
        entry = {"id": "g", "text": "b gains", "measure": "gain", "treatment": "b"}
        (spec,) = parse_claims([entry | {"control": "a"}], "test.toml")
        (fc,) = judge_claims((spec,), _paired_frames(0.5))
        assert isinstance(fc, FunctionClaim) and fc.verdict == "supported"
        assert fc.judgement.reason == "supported"
        row = fc.row(MEASURES["gain"].description)
        assert row.measure.startswith("minus the final error") and row.verdict == "supported"
    finally:
        MEASURES.pop("gain")
    with pytest.raises(InputError, match="measure"):
        parse_claims([{"id": "g", "text": "t", "measure": "gain"}], "test.toml")


def test_a_registered_rate_measure(tmp_path):
    def half(spec, data):
        return RateClaim(spec, "supported", f"{len(data.runs)} runs", "by construction")

    register_measure(RateMeasure("half", "a rate", half))
    try:
        (spec,) = parse_claims([{"id": "h", "text": "t", "measure": "half"}], "x.toml")
        (rc,) = judge_claims((spec,), _paired_frames(1.0))
        assert rc.row("a rate").effect == "72 runs"
    finally:
        MEASURES.pop("half")


def test_families_name_identity_keys():
    spec = ClaimSpec("c", "t", "final", family=(("fitness", ("feasible-first",)),))
    scene = {"scenario": "cluttered", "fitness": "feasible-first"}
    assert spec.selects(scene, "cluttered-feasible-first")
    assert not spec.selects(scene | {"fitness": "paper"}, "cluttered")
    alias = ClaimSpec("c", "t", "final", family=(("functions", ("sphere",)), ("dims", (10,))))
    assert alias.selects({"function": "sphere", "dim": 10}, "sphere-10d-i1")
    assert not alias.selects({"function": "sphere", "dim": 30}, "sphere-30d-i1")
    (parsed,) = parse_claims(
        [{"id": "c", "text": "t", "measure": "final", "family": {"bbob": [1, 2]}}], "x.toml"
    )
    assert parsed.family == (("bbob", (1, 2)),) and parsed.selects({"bbob": 2}, "f2")
    # A key no stored problem has is an error, not an empty family.
    typo = ClaimSpec("c", "t", "final", treatment="b", control="a",
                     family=(("instanse", (1,)),))  # fmt: skip
    with pytest.raises(InputError, match="'instanse' is no identity key"):
        judge_claims((typo,), _paired_frames(0.5))


def test_judge_names_the_control_it_is_given():
    data = _paired_frames(0.5)
    spec = ClaimSpec("c", "t", "final", treatment="b", control="a", boundaries=())
    (fc,) = judge_claims((spec,), data)
    j = judge({"x": fc.judgement.primary, "y": fc.judgement.primary},
              {"b-vs": {"x": fc.judgement.primary.__class__(**{
                  **fc.judgement.primary.__dict__, "verdict": "not supported"})}},
              control="the baseline", matched="b-vs", equivalent={"x": True})  # fmt: skip
    assert j.verdict == "explained by step size"
    assert j.reason.startswith("supported against the baseline, not against b-vs")
    assert "PSO" not in j.reason


def test_tuning_rule_reads_each_solvers_parameters():
    """The tuned Vmax per mode from the stored parameters, whatever the labels say."""
    rows, cells = [], []
    for label, vmax, err in (("small", 0.05, 3.0), ("mid", 0.1, 1.0), ("big", 0.2, 2.0)):
        params = {"boundary": "clip", "vmax": vmax}
        cells.append({"problem": "p", "solver": label, "config": {"solver": {"params": params}}})
        rows += [{"problem": p, "solver": label, "run": r, "status": "ok", "error": err + r}
                 for p in ("p", "q") for r in range(3)]  # fmt: skip
    assert tuned_vmax(pd.DataFrame(rows), pd.DataFrame(cells)) == {"clip": 0.1}
    with pytest.raises(InputError, match="no solver"):
        tuned_vmax(pd.DataFrame(rows))  # the labels name no Vmax


def test_claims_section_names_what_the_claims_name(tmp_path):
    spec = ClaimSpec("g", "b beats a.", "final", treatment="b", control="a",
                     control_text="the plain a")  # fmt: skip
    (fc,) = judge_claims((spec,), _paired_frames(0.5))
    cfg = StudyConfig(name="s", seed=0, runs=12, problems=(), solvers=())
    inputs = ReportInputs(tmp_path, (StudyRun(cfg, tmp_path / "s.db"),), judged={"s": (fc,)})
    text = ClaimsSection().render(inputs).markdown
    assert "probability that B does better" in text and "against the plain a under" in text
    assert "| effect against the plain a, default boundary [95% CI] |" in text
    assert "| b beats a. | final error f - f* (all problems) | A12 1.00" in text
    assert "PSO" not in text and "VPSO" not in text
