"""Claims with a pre-specified measure, the right test family, controls and robustness.

A claim compares a *treatment* solver with a *control* on a *family* of problems, with
one primary measure fixed before the runs (in the study file):

- ``final``: the final error ``fun - f*`` (lower is better);
- ``auc``: the area under each run's ECDF over log evaluations (higher is better: the
  mean over the targets of how early, on a log scale, the run reached each target; see
  :func:`ecdf_area`).

The effect is the Vargha-Delaney A12 *that the treatment is better* (0.5: no effect),
averaged over the family's problems, beside the paired probability of superiority (the
share of paired runs the treatment wins, ties half: the effect the paired test sees).
Its 95% interval is a hierarchical bootstrap over problems (clusters, by default
functions, then problems within a cluster, then paired runs: runs of the two solvers with
the same index share their seed and so their initial swarm); the interval over runs only
(problems fixed) is reported beside. Per problem the test is the paired Wilcoxon
signed-rank test (:func:`compare`):

- ``supported``: the interval over problems lies above 0.5, no problem shows the treatment
  worse at raw ``p < alpha``, and at least ``min_share`` of them (default 0) a significant
  advantage after Holm's correction over the family's problems;
- ``contradicted``: the same the other way round;
- ``mixed``: Holm-significant differences both ways;
- ``contradicted on F``: a function F of the family is significantly worse (its A12
  interval, dimensions as strata, at level ``1 - alpha / k`` for the family's ``k``
  functions, lies below 0.5), whatever the pooled effect;
- ``not supported``: otherwise (the interval holds 0.5, a raw loss, or too few problems).

Wins are counted after Holm, losses for the "worse nowhere" check are not: the check
protects the claim's reader from a harm the pooled effect hides, so the error to bound is
missing a real loss, not reporting a false one; Holm would make the check easier to pass
the more problems the family has. A false raw loss can only withhold ``supported``.

A claim is then judged against its controls and across boundary modes (:func:`judge`):
where it is supported against the plain control, the *matched* control decides (a PSO
whose Vmax a calibration stage found equivalent to the treatment, by TOST on A12 within
a pre-specified margin, on separate instances). The claim is ``explained by step size``
where it is not supported against the matched control *and* that control is equivalent;
``step size not excluded`` where it is not supported against a control that is not shown
equivalent (the calibration found no equivalent Vmax, or no control is calibrated: a loss
to a smaller-Vmax PSO alone says that a smaller step helps, not that the treatment is
such a PSO). Supported under some boundary modes only, it is ``not robust``; under all
and against the matched control, ``supported``.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from planners.validation import InputError

from ..evidence import holm
from ._effects import cluster_labels, effects, function_table, interval, paired_table

__all__ = [
    "Comparison", "Judgement", "compare", "judge", "ecdf_area", "VERDICTS", "CONTRADICTED_ON",
]  # fmt: skip

VERDICTS = ("supported", "contradicted", "mixed", "not supported")
#: The prefix of a verdict naming the functions where the claim is contradicted.
CONTRADICTED_ON = "contradicted on"


@dataclass(frozen=True)
class Comparison:
    """One treatment-control comparison on one family of problems.

    ``ci`` is the interval over problems (hierarchical), ``ci_runs`` over runs only;
    ``ps`` the paired probability of superiority; ``losses`` are Holm-significant,
    ``raw_losses`` those at raw ``p < alpha``; ``functions`` the per-function table
    (:func:`analysis.report.function_table`)."""

    treatment: str
    control: str
    family: tuple[str, ...]
    measure: str
    verdict: str
    wins: int
    losses: int
    effect: float
    ci: tuple[float, float]
    table: pd.DataFrame = field(repr=False)
    ci_runs: tuple[float, float] = (np.nan, np.nan)
    ps: float = np.nan
    ps_ci: tuple[float, float] = (np.nan, np.nan)
    raw_losses: int = 0
    functions: pd.DataFrame = field(default_factory=pd.DataFrame, repr=False)
    contradicted_on: tuple[str, ...] = ()

    @property
    def n(self) -> int:
        return len(self.family)

    def summary(self) -> str:
        """One sentence: counts, effects and intervals."""
        lo, hi = self.ci
        return (
            f"{self.treatment} vs {self.control}: significantly better on {self.wins} (Holm "
            f"over the {self.n}) and worse on {self.raw_losses} (raw p) of {self.n} problems; "
            f"A12 {self.effect:.2f} [{lo:.2f}, {hi:.2f}] over problems "
            f"([{self.ci_runs[0]:.2f}, {self.ci_runs[1]:.2f}] over runs), paired PS "
            f"{self.ps:.2f} [{self.ps_ci[0]:.2f}, {self.ps_ci[1]:.2f}]"
        )

    def worse_text(self) -> str:
        """Where the claim is contradicted, with the function's effect (empty if nowhere)."""
        if not self.contradicted_on:
            return ""
        rows = self.functions[self.functions["dim"].eq("all")].set_index("function")
        return "; ".join(
            f"worse on {f}: A12 {rows.loc[f, 'a12']:.2f} [{rows.loc[f, 'lo']:.2f}, "
            f"{rows.loc[f, 'hi']:.2f}]"
            for f in self.contradicted_on
        )


def compare(
    values: pd.DataFrame,
    treatment: str,
    control: str,
    family: Sequence[str],
    *,
    measure: str = "value",
    higher_is_better: bool,
    alpha: float = 0.05,
    min_share: float = 0.0,
    n_boot: int = 1000,
    rng: int | np.random.Generator | None = 0,
    identity: Mapping[str, Mapping] | None = None,
    clusters: Sequence[str] = ("function",),
) -> Comparison:
    """The verdict of ``treatment`` against ``control`` on the problems ``family`` (see
    the module docstring for the rule; ``values``: problem, solver, run, value).

    ``identity`` (problem -> its identity: ``function``, ``dim``, ``instance``) gives the
    clusters of the interval over problems (the identity ``clusters`` keys) and the
    per-function table; without it every problem is a cluster of its own."""
    fam = tuple(family)
    gen = np.random.default_rng(rng)
    sub = values[values["problem"].isin(fam)]
    table = paired_table(sub, treatment, control, higher_is_better=higher_is_better)
    table["p_holm"] = holm(table["p"].to_numpy(float))
    sig, raw = table["p_holm"] < alpha, table["p"] < alpha
    better, worse = table["a12"] > 0.5, table["a12"] < 0.5
    wins, losses = int((sig & better).sum()), int((sig & worse).sum())
    raw_wins, raw_losses = int((raw & better).sum()), int((raw & worse).sum())
    eff = effects(sub, treatment, control, higher_is_better=higher_is_better, n_boot=n_boot,
                  rng=gen)  # fmt: skip
    labels = cluster_labels(eff.problems, identity, clusters)
    lo, hi = interval(eff.over_problems(labels, n_boot=n_boot, rng=gen))
    ps_ci = interval(eff.over_problems(labels, which="ps", n_boot=n_boot, rng=gen))
    functions = function_table(eff, table, identity, alpha=alpha, n_boot=n_boot, rng=gen)
    worse_on = tuple(functions.loc[functions["worse"], "function"]) if len(functions) else ()
    need = min_share * max(len(fam), 1)
    if wins and losses:
        verdict = "mixed"
    elif lo > 0.5 and not raw_losses and wins >= need:
        verdict = "supported"
    elif hi < 0.5 and not raw_wins and losses >= need:
        verdict = "contradicted"
    else:
        verdict = "not supported"
    if worse_on and verdict != "contradicted":
        verdict = f"{CONTRADICTED_ON} {', '.join(worse_on)}"
    return Comparison(
        treatment, control, fam, measure, verdict, wins, losses, eff.point(), (lo, hi), table,
        ci_runs=interval(eff.over_runs()), ps=eff.point("ps"), ps_ci=ps_ci,
        raw_losses=raw_losses, functions=functions, contradicted_on=worse_on,
    )  # fmt: skip


@dataclass(frozen=True)
class Judgement:
    """A claim's verdict after controls and robustness checks, with the reason."""

    verdict: str
    reason: str
    primary: Comparison
    boundaries: dict[str, str]
    controls: dict[str, str]


def _where(by_mode: Mapping[str, str], default: str) -> str:
    """Where a verdict holds, in words: everywhere, under the default mode, or nothing
    to say when the claim has one setting only."""
    if default == "-":
        return ""
    if len(set(by_mode.values())) == 1:
        return " under every boundary mode"
    return f" under the default boundary {default}"


def judge(
    primary: Mapping[str, Comparison],
    controls: Mapping[str, Mapping[str, Comparison]] | None = None,
    *,
    default: str | None = None,
    control: str = "the control",
    matched: str | None = None,
    equivalent: Mapping[str, bool] | None = None,
) -> Judgement:
    """Combine the comparisons of one claim.

    Parameters
    ----------
    primary : mapping boundary mode -> Comparison
        Treatment against the claim's control under each boundary mode (``"-"``: the claim
        names no mode).
    controls : mapping control name -> (mapping boundary mode -> Comparison), optional
        Treatment against each step-size control, under the modes available.
    default : str, optional
        The default mode (whose comparison is reported as the primary one); the first
        key of ``primary`` if not given.
    control : str
        How the reasons name the control (the claim's ``control_name``).
    matched : str, optional
        The control calibrated to move like the treatment (one of ``controls``); the
        others are reported, and decide only when no control is calibrated.
    equivalent : mapping mode -> bool, optional
        Whether the calibration found the matched control equivalent under each mode.

    Returns
    -------
    Judgement
        See the module docstring: ``explained by step size`` needs the effect to vanish
        against the matched control *and* that control to be equivalent; a control not
        shown equivalent that the treatment does not beat gives ``step size not excluded``.
    """
    default = next(iter(primary), "-") if default is None else default
    if default not in primary:
        raise InputError(f"claims: no comparison under the default boundary {default!r}")
    by_mode = {mode: c.verdict for mode, c in primary.items()}
    main = primary[default]
    supported = [m for m, v in by_mode.items() if v == "supported"]
    ctrl = {
        name: {mode: c.verdict for mode, c in modes.items()}
        for name, modes in (controls or {}).items()
    }
    summary = _joined(ctrl)
    if not supported:
        reason = f"{main.verdict}{_where(by_mode, default)}"
        return Judgement(main.verdict, reason, main, by_mode, summary)
    step = _step_size(ctrl, supported, matched, equivalent or {}, control)
    if step is not None:
        return Judgement(step[0], step[1], main, by_mode, summary)
    if len(supported) < len(by_mode):
        failed = ", ".join(f"{m}: {v}" for m, v in by_mode.items() if v != "supported")
        reason = f"supported only under {', '.join(supported)} ({failed})"
        return Judgement("not robust", reason, main, by_mode, summary)
    reason = "supported under every boundary mode and against every control"
    if matched in ctrl:
        reason = f"supported under every boundary mode, against {control} and {matched}"
        others = [c for c in ctrl if c != matched and summary[c] != "supported"]
        if others:
            reason += f" (not against {', '.join(others)}, a control not equivalent to it)"
    if default == "-":
        reason = f"supported against {control} and every step-size control" if ctrl else "supported"
    return Judgement("supported", reason, main, by_mode, summary)


def _step_size(ctrl, supported, matched, equivalent, control) -> tuple[str, str] | None:
    """The step-size verdict and reason where the claim is supported against the control,
    or None when the deciding controls are beaten there (see :func:`judge`)."""
    deciding = [matched] if matched in ctrl else list(ctrl)
    weak = [(n, m, v) for n in deciding for m, v in ctrl[n].items()
            if m in supported and v != "supported"]  # fmt: skip
    if not weak:
        return None
    eq = [(n, m, v) for n, m, v in weak if n == matched and equivalent.get(m, False)]
    text = ", ".join(f"{n} ({m}: {v})" for n, m, v in (eq or weak))
    if eq:
        return ("explained by step size", f"supported against {control}, not against {text}, "
                "which the calibration found equivalent")  # fmt: skip
    return ("step size not excluded", f"supported against {control}, not against {text}, "
            "which no calibration shows equivalent")  # fmt: skip


def _joined(ctrl: Mapping[str, Mapping[str, str]]) -> dict[str, str]:
    """Per control, its verdict over the modes: one word if every mode agrees, else each
    mode's (``reflect: mixed, absorb: supported``)."""
    out = {}
    for name, modes in ctrl.items():
        values = set(modes.values())
        if len(values) == 1:
            out[name] = values.pop()
        else:
            out[name] = ", ".join(f"{m}: {v}" for m, v in modes.items())
    return out


def ecdf_area(
    history: pd.DataFrame, targets: Mapping[str, np.ndarray], budget: Mapping[str, float]
) -> pd.DataFrame:
    """Each run's area under its ECDF over log evaluations, in [0, 1].

    For a run with first point ``n0`` and budget ``B`` (of its problem), a target first
    reached after ``e`` evaluations scores ``log(B / e) / log(B / n0)`` (1 if reached by
    the initial swarm, 0 if never); the area is the mean score over the problem's targets.

    Parameters
    ----------
    history : DataFrame
        ``problem, solver, run, nfev, best`` (best so far; rows at improvements suffice).
    targets : mapping problem -> array
        Absolute target values per problem.
    budget : mapping problem -> float
        The evaluation budget per problem (the same for the solvers compared).

    Returns
    -------
    DataFrame
        ``problem, solver, run, value``.
    """
    keys = ["problem", "solver", "run"]
    out = []
    for problem, h in history[history["problem"].isin(list(targets))].groupby("problem"):
        t = np.asarray(targets[problem], float)
        B = float(budget[problem])
        best = h["best"].to_numpy(float)
        nfev = h["nfev"].to_numpy(float)
        hit = np.where(best[:, None] <= t[None, :], nfev[:, None], np.inf)
        first = (
            pd.DataFrame(hit, index=pd.MultiIndex.from_frame(h[keys]))
            .groupby(level=keys, sort=False)
            .min()
        )
        n0 = h.groupby(keys, sort=False)["nfev"].min().reindex(first.index).to_numpy(float)
        e = first.to_numpy(float)
        span = np.log(B / n0)[:, None]
        with np.errstate(divide="ignore", invalid="ignore"):
            score = np.where(np.isfinite(e), np.log(B / np.maximum(e, n0[:, None])) / span, 0.0)
        score = np.clip(np.nan_to_num(score, nan=1.0), 0.0, 1.0)
        frame = first.index.to_frame(index=False).assign(value=score.mean(axis=1))
        out.append(frame)
    if not out:
        return pd.DataFrame(columns=[*keys, "value"])
    return pd.concat(out, ignore_index=True)
