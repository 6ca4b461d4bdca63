"""A ``module:Name`` solver from a study's ``solver_path`` runs on Dask workers: the
executor ships its module (a single file, or a package) before the first task, and the
Dask store equals the serial one; a module that fails to import there is refused with
one line saying how to install it."""

from __future__ import annotations

import sys
from pathlib import Path

import pandas as pd
import pytest

from analysis.harness import load_study, read_runs, run_study
from planners import InputError

distributed = pytest.importorskip("distributed")

SOLVER = '''
from dataclasses import dataclass

import numpy as np

from planners import OptimizeResult, resolve_rng


@dataclass(frozen=True)
class Mine:
    """Random search with its own history, one evaluation at a time."""

    iterations: int = 30

    def solve(self, problem, *, rng=None):
        gen, seed = resolve_rng(rng)
        lo, hi = np.asarray(problem.lower), np.asarray(problem.upper)
        X = lo + gen.random((self.iterations, lo.size)) * (hi - lo)
        f = problem.evaluate(X)
        best = np.minimum.accumulate(f)
        i = int(np.argmin(f))
        n = self.iterations
        return OptimizeResult(x=X[i], fun=float(f[i]), nfev=n, nit=n, history=best,
                              history_nfev=np.arange(1, n + 1), wall_time_s=0.0,
                              solver="mine", problem=problem.name, success=False,
                              message="budget used", seed=seed)
'''

STUDY = """
name = "local"
seed = 5
runs = 3
solver_path = ["plugins"]
[[problems]]
function = "sphere"
dim = 3
[[solvers]]
name = "{module}:Mine"
label = "mine"
"""

COMPARED = ["problem", "solver", "run", "seed", "fun", "nfev"]


def _study(tmp_path: Path, module: str, files: dict[str, str]) -> Path:
    for rel, text in files.items():
        path = tmp_path / "plugins" / rel
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text)
    study = tmp_path / f"{module.replace('.', '_')}.toml"
    study.write_text(STUDY.format(module=module))
    return study


@pytest.fixture(scope="module")
def cluster():
    with distributed.LocalCluster(
        n_workers=1,
        threads_per_worker=1,
        host="127.0.0.1",
        dashboard_address=None,
        processes=True,
    ) as c:
        yield c


@pytest.fixture(autouse=True)
def _forget_plugins():
    """Each test imports its own plugin modules: forget them (and their path) after."""
    path, modules = list(sys.path), set(sys.modules)
    yield
    sys.path[:] = path
    for name in set(sys.modules) - modules:
        del sys.modules[name]


def _serial_and_dask(tmp_path: Path, study: Path, cluster) -> None:
    cfg = load_study(study)
    serial = run_study(cfg, tmp_path / "serial.db", workers=1, progress=False)
    dask = run_study(cfg, tmp_path / "dask.db", scheduler=cluster.scheduler_address, progress=False)
    assert serial.failed == dask.failed == 0 and dask.ran == 3
    a, b = (read_runs(tmp_path / f)[COMPARED] for f in ("serial.db", "dask.db"))
    pd.testing.assert_frame_equal(
        a.sort_values("run").reset_index(drop=True), b.sort_values("run").reset_index(drop=True)
    )


def test_a_local_module_is_shipped_to_the_workers(tmp_path, cluster):
    study = _study(tmp_path, "localsolver", {"localsolver.py": SOLVER})
    _serial_and_dask(tmp_path, study, cluster)


def test_a_local_package_is_shipped_zipped(tmp_path, cluster):
    files = {"localpkg/__init__.py": "", "localpkg/solvers.py": SOLVER}
    study = _study(tmp_path, "localpkg.solvers", files)
    _serial_and_dask(tmp_path, study, cluster)


def test_a_module_that_fails_on_the_workers_is_refused(tmp_path, cluster):
    # Importable on the driver, not where the worker runs it (a path it does not have).
    guard = "import multiprocessing\n"  # a Dask worker is a child process; the driver not
    guard += "if multiprocessing.parent_process() is not None:\n"
    guard += "    raise ImportError('needs a library the workers lack')\n"
    study = _study(tmp_path, "badsolver", {"badsolver.py": guard + SOLVER})
    cfg = load_study(study)
    with pytest.raises(InputError, match=r"solver module 'badsolver'.*install it on every worker"):
        run_study(cfg, tmp_path / "dask.db", scheduler=cluster.scheduler_address, progress=False)


def test_an_installed_module_the_workers_lack_is_refused(tmp_path, cluster, monkeypatch):
    # Taken for installed here (so not shipped); the workers do not have its directory.
    from analysis.harness import _executors

    study = _study(tmp_path, "sitesolver", {"sitesolver.py": SOLVER})
    monkeypatch.setattr(_executors, "_installed_dirs", lambda: {(tmp_path / "plugins").resolve()})
    cfg = load_study(study)
    with pytest.raises(InputError, match=r"'sitesolver' is installed here but not on the Dask"):
        run_study(cfg, tmp_path / "dask.db", scheduler=cluster.scheduler_address, progress=False)
