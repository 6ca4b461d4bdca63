"""A claim's effects, per problem and pooled: A12 and the paired probability of superiority,
with bootstrap intervals over runs only or over problems (hierarchically), and per function.

One :class:`Effects` holds, per problem, the point effects and a bank of replicates from
paired run resamples (runs with the same index share their seed, so they resample as
pairs); every interval here is a mean over problems of those banks:

- *over runs*: the problems fixed, the runs resampled (the family as it is);
- *over problems* (hierarchical, :func:`analysis.evidence.hierarchical_means`): clusters
  (by default functions), then problems within a cluster (instances, dimensions), then
  paired runs: the family as a sample of problems like these.
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd

from planners.validation import InputError

from ..evidence import a12, hierarchical_means, paired_superiority, wilcoxon

__all__ = [
    "Effects",
    "effects",
    "better_a12",
    "paired_table",
    "interval",
    "cluster_labels",
    "function_table",
    "pooled_a12_samples",
    "bootstrap_pooled_a12",
]


def better_a12(t: np.ndarray, c: np.ndarray, higher_is_better: bool) -> float:
    """Probability that a treatment value beats a control value, ties counting half
    (:func:`analysis.evidence.a12` in the claim's direction)."""
    sign = 1.0 if higher_is_better else -1.0
    return a12(sign * np.asarray(t, float), sign * np.asarray(c, float))


def _paired(
    values: pd.DataFrame, treatment: str, control: str
) -> Iterator[tuple[Any, np.ndarray, np.ndarray]]:
    """Per problem (in order): the values of ``treatment`` and ``control`` on the runs both
    finished, paired by run index."""
    wide = values.pivot_table(index=["problem", "run"], columns="solver", values="value")
    missing = {treatment, control} - set(wide.columns)
    if missing:
        raise InputError(f"claims: no runs of solver(s) {sorted(missing)}")
    names = wide.index.get_level_values("problem").unique()
    both = wide[[treatment, control]].dropna()
    # pivot_table sorts its index: each problem's paired runs are one block of rows.
    at = names.get_indexer(both.index.get_level_values("problem"))
    bounds = np.searchsorted(at, np.arange(len(names) + 1))
    arr = both.to_numpy(float)
    for k, problem in enumerate(names):
        block = arr[bounds[k] : bounds[k + 1]]
        yield problem, block[:, 0], block[:, 1]


def paired_table(
    values: pd.DataFrame, treatment: str, control: str, *, higher_is_better: bool
) -> pd.DataFrame:
    """Per problem: paired runs of ``treatment`` and ``control``, medians, A12 and paired
    probability of superiority (treatment better), Wilcoxon p.

    ``values`` has columns ``problem``, ``solver``, ``run``, ``value``; runs pair by index.
    """
    sign = 1.0 if higher_is_better else -1.0
    rows = []
    for problem, t, c in _paired(values, treatment, control):
        row = {"problem": problem, "n": len(t), "median_t": np.nan, "median_c": np.nan}
        row |= {"a12": np.nan, "ps": np.nan, "p": np.nan}
        if len(t):
            row |= {"median_t": np.median(t), "median_c": np.median(c)}
            row |= {"a12": better_a12(t, c, higher_is_better), "p": wilcoxon(t, c).pvalue}
            row["ps"] = paired_superiority(sign * t, sign * c)
        rows.append(row)
    return pd.DataFrame(rows)


@dataclass(frozen=True)
class Effects:
    """Per problem: A12 and paired PS (treatment better) and ``(P, B)`` banks of their
    replicates over paired run resamples."""

    problems: tuple[str, ...]
    a12: np.ndarray
    ps: np.ndarray
    a12_bank: np.ndarray
    ps_bank: np.ndarray

    def subset(self, problems: Sequence[str]) -> Effects:
        keep = [i for i, p in enumerate(self.problems) if p in set(problems)]
        return Effects(tuple(self.problems[i] for i in keep), self.a12[keep], self.ps[keep],
                       self.a12_bank[keep], self.ps_bank[keep])  # fmt: skip

    def point(self, which: str = "a12") -> float:
        v = self.a12 if which == "a12" else self.ps
        return float(v.mean()) if v.size else math.nan

    def over_runs(self, which: str = "a12") -> np.ndarray:
        """Replicates of the mean over the (fixed) problems, runs resampled."""
        bank = self.a12_bank if which == "a12" else self.ps_bank
        return bank.mean(axis=0) if bank.size else np.zeros(0)

    def over_problems(self, clusters, *, which="a12", n_boot=1000, rng=0, resample=True):
        """Hierarchical replicates (clusters, problems within, runs; see the module)."""
        if not self.problems:
            return np.zeros(0)
        bank = self.a12_bank if which == "a12" else self.ps_bank
        return hierarchical_means(bank, clusters, n_boot=n_boot, rng=rng,
                                  resample_clusters=resample)  # fmt: skip


def effects(
    values: pd.DataFrame,
    treatment: str,
    control: str,
    *,
    higher_is_better: bool,
    n_boot: int = 1000,
    rng: int | np.random.Generator | None = 0,
) -> Effects:
    """The :class:`Effects` of ``treatment`` against ``control`` on every problem of
    ``values`` with paired runs (``n_boot`` paired run resamples per problem)."""
    gen = np.random.default_rng(rng)
    sign = 1.0 if higher_is_better else -1.0
    names, pa, pp, ba, bp = [], [], [], [], []
    for problem, t, c in _paired(values, treatment, control):
        t, c, n = sign * t, sign * c, len(t)
        if n == 0:
            continue
        idx = gen.integers(0, n, (n_boot, n))
        names.append(problem)
        pa.append(a12(t, c))
        pp.append(paired_superiority(t, c))
        ba.append(a12(t[idx], c[idx]))
        bp.append(paired_superiority(t[idx], c[idx]))
    shape = (len(names), n_boot)
    banks = (np.asarray(b, float).reshape(shape) for b in (ba, bp))
    return Effects(tuple(names), np.asarray(pa, float), np.asarray(pp, float), *banks)


def interval(samples: np.ndarray, level: float = 0.95) -> tuple[float, float]:
    """The percentile interval of bootstrap replicates (NaN without any)."""
    if not np.size(samples):
        return (math.nan, math.nan)
    tail = (1 - level) / 2 * 100
    lo, hi = np.percentile(samples, [tail, 100 - tail])
    return float(lo), float(hi)


def cluster_labels(
    problems: Sequence[str], identity: Mapping[str, Mapping] | None, keys: Sequence[str]
) -> list[tuple]:
    """Each problem's cluster: its values of the identity ``keys`` (its own name when it
    has none of them: a problem of no known function is a cluster of its own)."""
    out = []
    for p in problems:
        ident = (identity or {}).get(p, {})
        label = tuple(ident.get(k) for k in keys)
        out.append(label if any(v is not None for v in label) else (p,))
    return out


def function_table(
    eff: Effects,
    table: pd.DataFrame,
    identity: Mapping[str, Mapping] | None,
    *,
    alpha: float = 0.05,
    n_boot: int = 1000,
    rng: int | np.random.Generator | None = 0,
) -> pd.DataFrame:
    """The effect per function and dimension, and per function over its dimensions
    (``dim`` "all"): A12 with its 95% interval (problems within the group resampled, then
    runs; a function's dimensions are strata), paired PS, the wins (Holm over the family,
    from ``table``'s ``p_holm``) and losses (raw p < alpha) of its problems, and ``worse``:
    the function's A12 interval at level ``1 - alpha / k`` (Bonferroni over its ``k``
    functions) lies below 0.5. Empty when no problem has a known function."""
    ident = identity or {}
    fn = {p: ident.get(p, {}).get("function") for p in eff.problems}
    functions = list(dict.fromkeys(f for f in fn.values() if f is not None))
    if not functions:
        return pd.DataFrame()
    gen = np.random.default_rng(rng)
    t = table.set_index("problem")
    level = 1 - alpha / len(functions)
    rows = []
    for f in functions:
        probs = [p for p in eff.problems if fn[p] == f]
        dims = [ident[p].get("dim") for p in probs]
        for d in [*dict.fromkeys(dims), "all"]:
            at_d = [p for p in probs if ident[p].get("dim") == d]
            sub = eff.subset(probs if d == "all" else at_d)
            # A function over its dimensions: the dimensions are strata (fixed), instances
            # resampled within each; at one dimension: its instances resampled.
            strata = [ident[p].get("dim") for p in sub.problems] if d == "all" else sub.problems
            boot = sub.over_problems(list(strata), n_boot=n_boot, rng=gen, resample=d != "all")
            lo, hi = interval(boot)
            tt = t.loc[list(sub.problems)]
            raw = tt["p"] < alpha
            rows.append({
                "function": f, "dim": d, "problems": len(sub.problems), "a12": sub.point(),
                "lo": lo, "hi": hi, "ps": sub.point("ps"),
                "wins": int(((tt["p_holm"] < alpha) & (tt["a12"] > 0.5)).sum()),
                "losses": int((raw & (tt["a12"] < 0.5)).sum()),
                "worse": bool(d == "all" and interval(boot, level)[1] < 0.5),
            })  # fmt: skip
    return pd.DataFrame(rows)


def pooled_a12_samples(
    values: pd.DataFrame,
    treatment: str,
    control: str,
    *,
    higher_is_better: bool,
    n_boot: int = 1000,
    rng: int | np.random.Generator | None = 0,
) -> tuple[float, np.ndarray]:
    """The mean over problems of the treatment-better A12 and ``n_boot`` bootstrap
    replicates of it over runs (the problems fixed); ``(nan, [])`` without paired runs."""
    eff = effects(values, treatment, control, higher_is_better=higher_is_better,
                  n_boot=n_boot, rng=rng)  # fmt: skip
    return eff.point(), eff.over_runs()


def bootstrap_pooled_a12(
    values: pd.DataFrame,
    treatment: str,
    control: str,
    *,
    higher_is_better: bool,
    n_boot: int = 1000,
    rng: int | np.random.Generator | None = 0,
    level: float = 0.95,
) -> tuple[float, float, float]:
    """The mean over problems of the treatment-better A12, and a percentile bootstrap
    interval over runs (see :func:`pooled_a12_samples`)."""
    point, samples = pooled_a12_samples(
        values, treatment, control, higher_is_better=higher_is_better, n_boot=n_boot, rng=rng
    )
    return (point, *interval(samples, level))
