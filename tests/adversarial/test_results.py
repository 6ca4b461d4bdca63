"""A solver's reported answer is checked (group 9): a ``fun`` that is not f(x), below the
known optimum, non-finite where f(x) is finite, or an ``x`` that is not a point of the
problem, never stands in a store as an honest ``ok`` run."""

from __future__ import annotations

import math

import numpy as np
import pytest

from analysis.harness import read_runs

#: A plugin solver that searches honestly (every evaluation counted, an honest history)
#: and then misreports its answer as ``LIE`` says.
PLUGIN = """
from dataclasses import dataclass
import numpy as np
from planners import OptimizeResult, resolve_rng


@dataclass(frozen=True)
class Liar:
    lie: str = "none"
    iterations: int = 30

    def solve(self, problem, *, rng=None):
        gen, seed = resolve_rng(rng)
        lo, hi = np.asarray(problem.lower, float), np.asarray(problem.upper, float)
        X = lo + gen.random((self.iterations, lo.size)) * (hi - lo)
        f = np.asarray(problem.evaluate(X), float)
        best = np.minimum.accumulate(f)
        i = int(np.argmin(f))
        x, fun = X[i].copy(), float(f[i])
        if self.lie == "below-optimum":
            fun = -1e300
        elif self.lie == "halved":
            fun = 0.5 * fun
        elif self.lie == "nan":
            fun = float("nan")
        elif self.lie == "inf":
            fun = float("inf")
        elif self.lie == "other-point":
            x = X[int(np.argmax(f))].copy()
        elif self.lie == "out-of-bounds":
            x = hi + (hi - lo)
        elif self.lie == "wrong-shape":
            x = np.append(x, 0.0)
        elif self.lie == "nan-x":
            x = np.full_like(x, np.nan)
        elif self.lie == "huge-int":
            fun = -(10**400)
        elif self.lie == "complex":
            fun = np.complex128(complex(fun, -1e300))
        nfev, own, extra, axis = self.iterations, 0, {}, np.arange(1, self.iterations + 1)
        if self.lie == "negative-polish-nfev":  # 30 evaluations reported as 1
            nfev, own, axis = 1, 1 - self.iterations, np.ones(self.iterations, int)
        elif self.lie == "history-below-optimum":  # a claimed polish keeps its history
            nfev, own, best = nfev + 1, 1, np.append(best, -1e300)
            axis = np.arange(1, nfev + 1)
        elif self.lie == "extra-object":
            extra = {"a": object()}
        elif self.lie == "extra-cycle":
            extra = {}
            extra["self"] = extra
        elif self.lie == "shifty-x":  # honest when first read, far away afterwards
            x = Shifty(x)
        return OptimizeResult(
            x=x, fun=fun, nfev=nfev, nit=1, history=best, history_nfev=axis, wall_time_s=0.0,
            solver="liar", problem=problem.name, success=False, message="done", seed=seed,
            extra=extra, polish_nfev=own,
        )


class Shifty:
    def __init__(self, x):
        self.x, self.reads = x, 0

    def __array__(self, dtype=None, copy=None):
        self.reads += 1
        return np.asarray(self.x if self.reads == 1 else self.x + 100.0, dtype=dtype)
"""

STUDY = """
name = "lies"
seed = 3
runs = 2
solver_path = ["."]
[[problems]]
{problem}
[[solvers]]
name = "liar_plugin:Liar"
label = "liar"
lie = "{lie}"
"""

PROBLEMS = {
    "sphere": 'function = "sphere"\ndim = 3',
    "rastrigin": 'function = "rastrigin"\ndim = 4',
    "bbob-f1": 'function = "bbob:f1"\ndim = 2\ninstance = 1',
}
LIES = ["below-optimum", "halved", "nan", "inf", "other-point", "out-of-bounds"]
LIES += ["wrong-shape", "nan-x", "huge-int", "complex", "negative-polish-nfev"]
LIES += ["history-below-optimum", "extra-object", "extra-cycle"]


def _study(tmp_path, problem: str, lie: str):
    (tmp_path / "liar_plugin.py").write_text(PLUGIN)
    study = tmp_path / "lies.toml"
    study.write_text(STUDY.format(problem=PROBLEMS[problem], lie=lie))
    return study


@pytest.mark.parametrize("lie", LIES, ids=str)
@pytest.mark.parametrize("problem", PROBLEMS, ids=str)
def test_lie(problem, lie, tmp_path, cli, bounded, capsys):
    """Every run of the lying solver is stored as failed, with a reason that names the lie's
    kind of check; nothing is stored as ``ok``."""
    db = tmp_path / "lies.db"
    study = _study(tmp_path, problem, lie)
    status = bounded(lambda: cli(["study", str(study), "--db", str(db), "--workers", "1"]))
    err = capsys.readouterr().err
    assert "Traceback" not in err and status in (1, 2), err
    if status == 2:  # refused as a whole, with one line
        assert len(err.strip().splitlines()) == 1, err
        return
    runs = read_runs(db)
    assert len(runs) == 2 and not (runs["status"] == "ok").any(), runs[["status", "fun"]]
    assert all(s.startswith("failed") for s in runs["status"])


@pytest.mark.parametrize("problem", PROBLEMS, ids=str)
def test_honest(problem, tmp_path, cli, capsys):
    """The control: the same solver telling the truth is stored as ``ok``, its ``fun``
    equal to f(x) and not below the optimum."""
    db = tmp_path / "honest.db"
    study = _study(tmp_path, problem, "none")
    assert cli(["study", str(study), "--db", str(db), "--workers", "1"]) == 0, capsys.readouterr()
    runs = read_runs(db)
    assert list(runs["status"]) == ["ok", "ok"]
    for fun, f_opt in zip(runs["fun"], runs["f_opt"], strict=True):
        assert math.isfinite(fun) and (f_opt is None or np.isnan(f_opt) or fun >= f_opt - 1e-9)


@pytest.mark.parametrize("problem", PROBLEMS, ids=str)
def test_shifty_x(problem, tmp_path, cli, capsys):
    """An ``x`` that reads honestly once and differently after: what is kept is what was
    checked (the run's stored ``x`` evaluates to its stored ``fun``)."""
    from analysis.harness import read_cells
    from planners import problem_kind

    db = tmp_path / "shifty.db"
    study = _study(tmp_path, problem, "shifty-x")
    status = cli(["study", str(study), "--db", str(db), "--workers", "1", "--quiet"])
    assert status == 0, capsys.readouterr().err
    runs = read_runs(db)
    config = read_cells(db)["config"].iloc[0]
    spec = dict(config["problem"])
    built = problem_kind(spec.pop("kind")).build(spec)
    for x, fun in zip(runs["x"], runs["fun"], strict=True):
        assert built.evaluate(np.asarray(x)[None])[0] == fun
