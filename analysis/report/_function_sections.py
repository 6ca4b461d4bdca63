"""The sections on the benchmark functions: what the solvers' setting implies, the study's
design, its figures and the per-problem tables behind each paired claim.

Every number and label quoted comes from the study file (problems, runs, claims) or the
store (each solver's recorded parameters), through the claim that the section follows
(the first paired claim of its study).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import pandas as pd

from planners import make_solver

from ..evidence import to_csv
from ._calibration import MATCHED, Calibration
from ._figures import convergence_figure, ecdf_figure
from ._inputs import ReportInputs, StudyRun, number_word, plural, span, words
from ._measures import FunctionClaim, stability_range
from ._mechanism import mechanism_summary, mechanism_text, mechanism_trace
from ._sections import Rendered
from ._spec import FAMILY_ALIASES, ClaimSpec

__all__ = ["StabilitySection", "FunctionsSection", "PARAM_NAMES", "BOUNDS_TEXT"]

#: How the prose names a solver parameter.
PARAM_NAMES = {"vmax": "Vmax", "w": "w", "c1": "c1", "c2": "c2", "particles": "particles"}
#: How a table names a claim measure.
MEASURE_NAMES = {"auc": "ECDF area", "final": "final error"}
#: How a caption names the bounds of a boundary mode.
BOUNDS_TEXT = {"reflect": "reflecting", "absorb": "absorbing", "clip": "clipping"}


def _claim(inputs: ReportInputs, study: str) -> tuple[StudyRun, FunctionClaim] | None:
    run = inputs.study(study)
    paired = [j for j in inputs.judged.get(study, ()) if isinstance(j, FunctionClaim)]
    return (run, paired[0]) if run is not None and paired else None


def _default(spec: ClaimSpec) -> str | None:
    return spec.boundaries[0] if spec.boundaries else None


def _params(run: StudyRun, spec: ClaimSpec, solver: str) -> dict[str, Any]:
    return run.data.params(spec.label(solver, _default(spec)))


def _coefficients(p: dict[str, Any]) -> str:
    c1, c2 = p["c1"], p["c2"]
    return f"c1 = c2 = {c1:g}" if c1 == c2 else f"c1 = {c1:g}, c2 = {c2:g}"


def _dims(run: StudyRun, problems: list[str] | None = None) -> dict[str, int]:
    """Problem -> dimension (built from the study file; the Problem protocol's ``dim``)."""
    return {
        p.name: int(p.build().dim)
        for p in run.config.problems
        if problems is None or p.name in problems
    }


@dataclass(frozen=True)
class StabilitySection:
    """Poli's order-2 stability region for the treatment's coefficients, what the inertia
    schedule and the swarm size imply, and the velocity rule's work as measured
    (``mechanism.csv``): PSO, VPSO and the matched control with the functions study's
    settings, traced (:func:`mechanism_trace`) on one problem per function of the ``tuning``
    study (its smallest dimension and instance), one run per seed of ``seeds``."""

    study: str = "paper-functions"
    tuning: str = "paper-tuning"
    seeds: tuple[int, ...] = (0, 1, 2)
    name: str = "stability"

    @property
    def studies(self) -> tuple[str, ...]:
        """The studies this section reads."""
        return (self.study, self.tuning)

    def render(self, inputs: ReportInputs) -> Rendered:
        found = _claim(inputs, self.study)
        if found is None:
            return Rendered("")
        run, fc = found
        spec = fc.spec
        t = _params(run, spec, spec.treatment)
        T, C = spec.treatment.upper(), spec.control.upper()
        w0, w1 = t["w"] if isinstance(t["w"], list | tuple) else (t["w"], t["w"])
        lo, hi = stability_range(float(t["c1"]), float(t["c2"]))
        share = (w0 - hi) / (w0 - w1) if w0 != w1 else float(w0 > hi)
        r0, r1 = t.get("reset_range", (math.nan, math.nan))
        text = (
            f"With {_coefficients(t)} a {C} particle is order-2 stable only for inertia weights"
            f" w in [{lo:.3f}, {hi:.3f}] (Poli's condition c1 + c2 < 24 (1 - w^2) / (7 - 5 w))."
            f" The linear schedule {w0:g} -> {w1:g} stays above {hi:.2f} for the first "
            f"{100 * share:.0f}% of the iterations. A component beyond Vmax is clamped to Vmax "
            f"by {C} and reset by {T} to a magnitude uniform in [{r0:g}, {r1:g}] Vmax. "
        )
        measured, files = self._mechanism(inputs, run, spec)
        text += measured + (
            f"With {t['particles']} particles in {max(_dims(run).values())} dimensions the "
            "swarm spans a small subspace at a time, and the textbook optima at the centre of "
            "the box favour any centre-seeking swarm: the claims are judged on shifted "
            "instances."
        )
        return Rendered("\n".join(["## What the paper's setting implies", "", text, ""]), files)

    def _mechanism(self, inputs: ReportInputs, run: StudyRun, spec: ClaimSpec):
        """The measured paragraph and ``mechanism.csv`` (nothing without the tuning study)."""
        tuning = inputs.study(self.tuning)
        if tuning is None:
            return "", ()
        problems = _trace_problems(tuning)
        mode = _default(spec)
        solvers = {
            s: make_solver(s, **_params(run, spec, s)) for s in (spec.control, spec.treatment)
        }
        matched = spec.matched if spec.matched in spec.controls else None
        if matched is not None:
            solvers[matched] = make_solver(spec.control, **_params(run, spec, matched))
        summary = mechanism_summary(mechanism_trace(solvers, problems, self.seeds), spec.control)
        to_csv(summary.round(6), inputs.out / "mechanism.csv")
        others = ", ".join(f"{m} {v:g}" for m, v in sorted(inputs.vmax.items()) if m != mode)
        here = inputs.vmax.get(mode or "")
        cal = others if here is None else f"{here:g}; {others}" if others else f"{here:g}"
        names, bounds = words([str(p.name) for p in problems]), BOUNDS_TEXT.get(mode or "", mode)
        where = (
            f"Measured (`mechanism.csv`), with the functions study's settings under "
            f"{bounds} bounds, on {names} "
            f"of `{tuning.config.name}`, {plural(len(self.seeds), 'run')} each (seeds "
            f"{span(list(self.seeds))}, the same for every solver)"
            + (f", `{matched}` at the Vmax the calibration matched to {spec.treatment.upper()} "
               f"under these bounds ({cal})" if matched is not None and cal else "")
            + ". "
        )  # fmt: skip
        text = mechanism_text(summary, spec.control, spec.treatment, matched)
        return f"{where}{text} ", (inputs.out / "mechanism.csv",)


def _trace_problems(tuning: StudyRun) -> list[Any]:
    """One problem per function of a study: its smallest dimension, then instance."""
    ids = tuning.data.identities()
    first: dict[Any, tuple] = {}
    for name, i in ids.items():
        key = (i.get("dim", 0), i.get("instance", 0), name)
        f = i.get("function", name)
        first[f] = min(first.get(f, key), key)
    by_name = {p.name: p for p in tuning.config.problems}
    return [by_name[k[2]].build() for k in first.values()]


def _apart_text(spec: ClaimSpec) -> str:
    """``instance 0`` (singular for one value), as the comparison reported apart."""
    return "; ".join(
        f"{k if len(v) > 1 else FAMILY_ALIASES.get(k, (k,))[0]} {', '.join(map(str, v))}"
        for k, v in spec.apart
    )


@dataclass(frozen=True)
class FunctionsSection:
    """The functions study's design, Figure 1 (convergence on one shifted instance at the
    largest dimension), the runtime ECDFs per dimension, the calibration table of the
    matched control (CSV), each paired claim's verdicts per function and dimension beside
    the pooled effect with its intervals over problems and over runs (CSV), and its
    per-problem comparisons (CSV).

    ``matched`` is the label of the control whose Vmax the ``tuning`` study's calibration
    chose (:func:`analysis.report.calibrate`); ``figure_instance`` the instance Figure 1
    shows.
    """

    study: str = "paper-functions"
    tuning: str = "paper-tuning"
    matched: str = MATCHED
    figure_instance: int = 1
    name: str = "functions"

    @property
    def studies(self) -> tuple[str, ...]:
        """The studies this section reads."""
        return (self.study, self.tuning)

    def render(self, inputs: ReportInputs) -> Rendered:
        found = _claim(inputs, self.study)
        if found is None:
            return Rendered("")
        run, fc = found
        spec = fc.spec
        heading = f"## Benchmark functions: {spec.control.upper()} against {spec.treatment.upper()}"
        lines = [heading, "", self._design(inputs, run, spec), ""]
        figures, files = self._figures(inputs, run, spec)
        lines += figures
        cal = self._calibration(inputs)
        if cal is not None:
            text, path = calibration_table(cal, inputs)
            lines += text
            files.append(path)
        for j in inputs.judged.get(self.study, ()):
            if isinstance(j, FunctionClaim) and j.judgement is not None:
                text, path = function_verdicts(j, inputs)
                lines += text
                files.append(path)
        lines += ["Exploratory tables (not counted by any verdict):", ""]
        for j in inputs.judged.get(self.study, ()):
            if isinstance(j, FunctionClaim):
                line, path = _breakdown(j, inputs)
                lines.append(line)
                files.append(path)
        return Rendered("\n".join([*lines, ""]), tuple(files))

    def _design(self, inputs: ReportInputs, run: StudyRun, spec: ClaimSpec) -> str:
        ids = run.data.identities()
        t = _params(run, spec, spec.treatment)
        functions = {i.get("function") for i in ids.values()}
        dims = words([f"{d}-D" for d in sorted(set(_dims(run).values()))])
        apart = [p for p, i in ids.items() if spec.selects(i, p, "apart")]
        shifted = [i.get("instance") for p, i in ids.items() if p not in apart]
        w0, w1 = t["w"] if isinstance(t["w"], list | tuple) else (t["w"], t["w"])
        modes = list(spec.boundaries)
        boundary = ""
        if modes:
            shown = [f"`{modes[0]}`, the default", *(f"`{m}`" for m in modes[1:])]
            boundary = f"; every solver under each boundary mode ({', '.join(shown)})"
        return (
            f"{len(run.config.problems)} problems ({number_word(len(functions))} functions at "
            f"{dims}; {_apart_text(spec)} the textbook function, instances {span(shifted)} "
            f"shifted optima), {run.config.runs} runs per problem and solver, {t['particles']} "
            f"particles, {t['iterations']} iterations, w {w0:g} -> {w1:g}, {_coefficients(t)}, "
            f"Vmax {t['vmax']:g} of the range{boundary}. Runs with the same index share their "
            "seed, hence their initial positions. Controls: "
            f"{words([self._control(inputs, run, spec, c) for c in spec.controls])}."
        )

    def _calibration(self, inputs: ReportInputs) -> Calibration | None:
        return next((j for j in inputs.judged.get(self.tuning, ()) if isinstance(j, Calibration)),
                    None)  # fmt: skip

    def _control(self, inputs: ReportInputs, run: StudyRun, spec: ClaimSpec, c: str) -> str:
        tuning, cal = inputs.study(self.tuning), self._calibration(inputs)
        if c == self.matched and tuning is not None and cal is not None:
            found = ", ".join(
                f"{m}: {v:g}{'' if cal.equivalent[m] else ', the closest, not equivalent'}"
                for m, v in sorted(cal.vmax.items())
            )
            inst = sorted({i.get("instance") for i in tuning.data.identities().values()})
            return (
                f"`{c}` (Vmax matched to {spec.treatment.upper()} on instances {span(inst)} by "
                f"the `{tuning.config.name}` calibration: {found})"
            )
        base, mine = _params(run, spec, spec.control), _params(run, spec, c)
        diff = [f"{PARAM_NAMES.get(k, k)} {v:g}" for k, v in mine.items() if base.get(k) != v]
        return f"`{c}` ({', '.join(diff)})" if diff else f"`{c}`"

    def _figures(self, inputs: ReportInputs, run: StudyRun, spec: ClaimSpec):
        ids, data = run.data.identities(), run.data
        family = [p for p in run.config.problem_names if spec.selects(ids[p], p)]
        dims = _dims(run, family)
        top = max(dims.values())
        shown = [
            p for p in family if dims[p] == top and ids[p].get("instance") == self.figure_instance
        ]
        mode = _default(spec)
        solvers = [spec.label(s, mode) for s in (spec.control, spec.treatment, *spec.controls)]
        fig1 = convergence_figure(data.history, data.runs, shown, solvers, inputs.out)
        groups = {
            f"{d}-D, shifted instances": [p for p in family if dims[p] == d]
            for d in sorted(set(dims.values()))
        }
        ecdf = ecdf_figure(data.history, data.runs, groups, solvers, inputs.out)
        bounds = BOUNDS_TEXT.get(mode or "", f"`{mode}`")
        lines = [
            f"![Figure 1]({fig1})",
            "",
            f"*Figure 1 (the paper's Figure 1, on the shifted {top}-D instance "
            f"{self.figure_instance}): median best-so-far minus f* against evaluations, with the"
            f" interquartile band, {bounds} bounds.*",
            "",
            f"![ECDF]({ecdf})",
            "",
            "*Runtime ECDFs aggregated over the shifted instances (COCO style): share of "
            "(problem, run, target) triples reached against evaluations.*",
            "",
        ]
        return lines, [inputs.out / fig1, inputs.out / ecdf]


def _breakdown(fc: FunctionClaim, inputs: ReportInputs) -> tuple[str, Any]:
    """A paired claim's per-problem comparisons (exploratory) as CSV; the comparison on
    the problems reported apart stated beside."""
    frames = []
    for label, comps in [(fc.spec.control, fc.primary), *fc.controls.items()]:
        for mode, comp in comps.items():
            frames.append(comp.table.assign(control=label, boundary=mode))
    table = pd.concat(frames, ignore_index=True)
    name = f"claim_{fc.spec.id}.csv"
    to_csv(table, inputs.out / name)
    book = fc.textbook
    text = (
        f"On the textbook instances ({_apart_text(fc.spec)}, reported apart): {book.summary()}."
        if book is not None
        else ""
    )
    line = (
        f"- `{name}`: the {len(table)} per-problem comparisons behind *{fc.spec.text}* "
        f"(every control and boundary mode; medians, A12, Wilcoxon p, Holm). {text}"
    )
    return line, inputs.out / name


def _ci(a: float, lo: float, hi: float) -> str:
    return f"{a:.2f} [{lo:.2f}, {hi:.2f}]"


def calibration_table(cal: Calibration, inputs: ReportInputs) -> tuple[list[str], Any]:
    """The calibration table (Markdown, and ``calibration.csv``): per mode and Vmax, A12
    (VPSO better) with its interval and the TOST p per measure, and whether equivalent."""
    spec, t = cal.spec, cal.table
    to_csv(t, inputs.out / "calibration.csv")
    measures = list(spec.measures)
    lo, hi = spec.margin
    names = [MEASURE_NAMES.get(m, m) for m in measures]
    head = "| boundary | Vmax | " + " | ".join(f"{m}: A12 [95% CI] | {m}: TOST p" for m in names)
    lines = [
        f"Calibration of `{MATCHED}` (`{spec.id}`, fixed before the runs): PSO over a Vmax grid "
        f"against {spec.treatment.upper()} on the tuning instances; A12 that "
        f"{spec.treatment.upper()} is better, equivalence by TOST within [{lo:g}, {hi:g}] at "
        f"alpha {spec.alpha:g} on every measure (`calibration.csv`). The matched Vmax of a mode "
        "has the smallest larger TOST p; **bold**: matched.",
        "",
        head + " | equivalent |",
        "| --- | ---: | " + " | ".join("---: | ---:" for _ in measures) + " | --- |",
    ]
    for (mode, vmax), g in t.groupby(["boundary", "vmax"], sort=False):
        g = g.set_index("measure")
        cells = " | ".join(
            f"{_ci(g.loc[m, 'a12'], g.loc[m, 'lo'], g.loc[m, 'hi'])} | {g.loc[m, 'p_tost']:.3f}"
            for m in measures
        )
        eq = "yes" if g["equivalent"].all() else "no"
        v = f"**{vmax:g}**" if cal.vmax.get(mode) == vmax else f"{vmax:g}"
        lines.append(f"| {mode} | {v} | {cells} | {eq} |")
    return [*lines, ""], inputs.out / "calibration.csv"


def function_verdicts(fc: FunctionClaim, inputs: ReportInputs) -> tuple[list[str], Any]:
    """A claim's effect per function and dimension beside the pooled one, against its
    control and its matched control under the default mode (Markdown), and under every
    mode and control (``claim_ID_functions.csv``)."""
    spec = fc.spec
    mode = next(iter(fc.primary))
    frames = [
        comp.functions.assign(control=label, boundary=m)
        for label, comps in [(spec.control, fc.primary), *fc.controls.items()]
        for m, comp in comps.items()
        if len(comp.functions)
    ]
    name = f"claim_{spec.id}_functions.csv"
    to_csv(pd.concat(frames, ignore_index=True) if frames else pd.DataFrame(), inputs.out / name)
    shown = [(spec.control_name, fc.primary[mode])]
    if spec.matched in fc.controls:
        shown.append((spec.matched, fc.controls[spec.matched][mode]))
    head = "| function | dim | " + " | ".join(
        f"against {c}: A12 [95% CI] | paired PS | better / worse" for c, _ in shown
    )
    lines = [
        f"*{spec.text}* per function ({mode}; `{name}`): A12 that {spec.treatment.upper()} is "
        "better with its interval over instances and runs, paired probability of superiority, "
        "problems better (Holm over the family) and worse (raw p); **worse**: the function's "
        "interval (Bonferroni over the family's functions) lies below 0.5.",
        "",
        head + " |",
        "| --- | --- | " + " | ".join("---: | ---: | ---:" for _ in shown) + " |",
    ]
    for k, row in shown[0][1].functions.iterrows():
        cells = []
        for _, comp in shown:
            r = comp.functions.loc[k]
            a = _ci(r["a12"], r["lo"], r["hi"])
            cells.append(f"{'**' + a + '**' if r['worse'] else a} | {r['ps']:.2f} | "
                         f"{r['wins']} / {r['losses']}")  # fmt: skip
        lines.append(f"| {row['function']} | {row['dim']} | {' | '.join(cells)} |")
    pooled = [
        f"{_ci(c.effect, *c.ci)} (over runs [{c.ci_runs[0]:.2f}, {c.ci_runs[1]:.2f}]) | "
        f"{c.ps:.2f} [{c.ps_ci[0]:.2f}, {c.ps_ci[1]:.2f}] | {c.wins} / {c.raw_losses}"
        for _, c in shown
    ]
    lines.append(f"| pooled | all | {' | '.join(pooled)} |")
    return [*lines, ""], inputs.out / name
