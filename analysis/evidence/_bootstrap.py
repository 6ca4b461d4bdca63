"""Effects over problems: the paired probability of superiority, a hierarchical bootstrap of
a mean over problems, and the equivalence test (TOST) on a bootstrapped effect.

Pure functions of numbers. Direction as in :func:`analysis.evidence.a12`: a value
*larger* than one half means ``x`` tends to be larger.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from scipy import stats

from planners.validation import InputError

__all__ = ["paired_superiority", "hierarchical_means", "tost"]


def paired_superiority(x: object, y: object) -> float | np.ndarray:
    """The paired probability of superiority: the share of pairs with ``x_i > y_i``, ties
    counting one half, ``PS = (#{x_i > y_i} + 0.5 #{x_i = y_i}) / n``.

    It is the effect size that matches a paired test (the sign test counts the same pairs;
    the Wilcoxon signed-rank test weighs them by rank), where :func:`a12` compares every
    ``x_i`` with every ``y_j`` and ignores the pairing. Batches ``(..., n)`` give one value
    per leading index.

    Examples
    --------
    >>> paired_superiority([3.0, 1.0, 2.0, 5.0], [1.0, 2.0, 2.0, 4.0])
    0.625
    """
    xa, ya = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    if xa.shape != ya.shape or xa.ndim == 0 or xa.shape[-1] == 0:
        raise InputError(f"paired_superiority: paired samples of shapes {xa.shape}, {ya.shape}")
    if np.isnan(xa).any() or np.isnan(ya).any():
        raise InputError("paired_superiority: sample contains NaN (drop failed runs first)")
    out = ((xa > ya) + 0.5 * (xa == ya)).mean(axis=-1)
    return float(out) if out.ndim == 0 else out


def hierarchical_means(
    bank: np.ndarray,
    clusters: Sequence[object],
    *,
    n_boot: int = 1000,
    rng: int | np.random.Generator | None = 0,
    resample_clusters: bool = True,
) -> np.ndarray:
    """Bootstrap replicates of a mean over problems, problems drawn in two stages.

    Each replicate draws clusters with replacement (``resample_clusters``; otherwise every
    cluster once: a stratified bootstrap), then as many problems as the cluster holds from
    it with replacement, and for each drawn problem one of its run-level replicates in
    ``bank`` (a fresh draw for every copy): the three stages clusters (functions), problems
    within a cluster (instances), paired runs within a problem. The replicate is the mean
    over the drawn problems, as the point estimate is the mean over the problems.

    Parameters
    ----------
    bank : ndarray, shape (P, K)
        Per problem, ``K`` replicates of its effect from resampled runs (the point estimate
        is ``bank``'s mean over problems of the unresampled effect, computed by the caller).
    clusters : sequence of length P
        The cluster of each problem (any hashable label).
    n_boot : int
        Replicates.
    resample_clusters : bool
        Draw the clusters too (generalise over them) or keep each once (they are fixed).

    Returns
    -------
    ndarray, shape (n_boot,)
    """
    bank = np.asarray(bank, dtype=float)
    if bank.ndim != 2 or len(clusters) != bank.shape[0] or not bank.size:
        raise InputError(f"hierarchical_means: bank {bank.shape} and {len(clusters)} clusters")
    gen = np.random.default_rng(rng)
    labels = list(dict.fromkeys(clusters))
    members = [np.flatnonzero([c == lab for c in clusters]) for lab in labels]
    sizes = np.array([m.size for m in members])
    table = np.zeros((len(labels), sizes.max()), dtype=int)
    for g, m in enumerate(members):
        table[g, : m.size] = m
    G, S = len(labels), int(sizes.max())
    if resample_clusters:
        drawn = gen.integers(0, G, (n_boot, G))
    else:
        drawn = np.broadcast_to(np.arange(G), (n_boot, G))
    size = sizes[drawn][..., None]  # (B, G, 1)
    pos = np.minimum((gen.random((n_boot, G, S)) * size).astype(int), size - 1)
    problems = table[drawn[..., None], pos]  # (B, G, S)
    values = bank[problems, gen.integers(0, bank.shape[1], problems.shape)]
    keep = np.arange(S) < size  # only the first size[g] draws of a cluster count
    return (values * keep).sum(axis=(1, 2)) / keep.sum(axis=(1, 2))


def tost(estimate: float, se: float, low: float, high: float) -> float:
    """The p-value of the two one-sided tests (Schuirmann's TOST) that an effect lies
    inside the equivalence margin ``(low, high)``, on a normal approximation with standard
    error ``se`` (here: the standard deviation of bootstrap replicates).

    ``p = max(1 - Phi((estimate - low) / se), Phi((estimate - high) / se))``: equivalence
    is shown at level ``alpha`` when ``p < alpha``, that is when the ``1 - 2 alpha``
    normal interval lies inside the margin.

    Examples
    --------
    >>> round(tost(0.5, 0.03, 0.44, 0.56), 5)  # 2 standard errors from either bound
    0.02275
    """
    if not low < high:
        raise InputError(f"tost: the margin ({low}, {high}) is empty")
    if not np.isfinite(estimate) or not np.isfinite(se) or se < 0:
        return float("nan")
    if se == 0:
        return 0.0 if low < estimate < high else 1.0
    p_low = stats.norm.sf((estimate - low) / se)
    p_high = stats.norm.cdf((estimate - high) / se)
    return float(max(p_low, p_high))
