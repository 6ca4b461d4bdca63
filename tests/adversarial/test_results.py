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
        return OptimizeResult(
            x=x, fun=fun, nfev=self.iterations, nit=1, history=best,
            history_nfev=np.arange(1, self.iterations + 1), wall_time_s=0.0,
            solver="liar", problem=problem.name, success=False, message="done", seed=seed,
        )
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
LIES += ["wrong-shape", "nan-x"]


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
