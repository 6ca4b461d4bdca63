"""What a store records of a study does not move when the harness changes how it asks: the
cell hashes and the packages a run's code fingerprint names are those commit 292f9a6
wrote, and a polished solver's base is named because it declares one (``Polished``)."""

from __future__ import annotations

import dataclasses
import sys
from dataclasses import dataclass
from pathlib import Path

from analysis.harness import code_fingerprint, load_study
from analysis.harness._study import current_codes
from planners import make_solver, problem_kind

ROOT = Path(__file__).resolve().parents[2]

STUDY = """
name = "pin"
seed = 1
runs = 2
[[problems]]
function = "sphere"
dim = 3
[[problems]]
function = "rastrigin"
dim = 2
instance = 2
[[problems]]
scenario = "paper"
[[solvers]]
name = "pso"
[[solvers]]
name = "vpso"
iterations = 30
[[solvers]]
name = "vpso+ipopt"
[[solvers]]
name = "random-search"
[[solvers]]
name = "de"
[[solvers]]
name = "cmaes"
[[solvers]]
name = "nelder-mead"
"""

#: (problem, solver) -> cell hash, as commit 292f9a6 computes them for STUDY (and for
#: analysis/studies/paper-paths.toml's "paper" cells of PSO and VPSO+IPOPT).
HASHES_292F9A6 = {
    ("sphere-3d", "pso"): "d96d86962a016f4d",
    ("sphere-3d", "vpso"): "be6908012c9b579f",
    ("sphere-3d", "random-search"): "9b7a68beba978a33",
    ("sphere-3d", "de"): "5d70c7faf8891893",
    ("sphere-3d", "cmaes"): "47199d023feafbf4",
    ("sphere-3d", "nelder-mead"): "c0433b6b0957d478",
    ("rastrigin-2d-i2", "pso"): "83d2368f1ae4bc5f",
    ("rastrigin-2d-i2", "vpso"): "fdb75835106dcd72",
    ("rastrigin-2d-i2", "cmaes"): "0552d73061d6a8d2",
    ("rastrigin-2d-i2", "nelder-mead"): "e9c2ac9f8729f6df",
}
PAPER_292F9A6 = {("paper", "pso"): "3ef5ffd0f606507a", ("paper", "vpso+ipopt"): "69fd10de8cf98587"}


def _cells(tmp_path: Path) -> tuple[dict, dict]:
    path = tmp_path / "pin.toml"
    path.write_text(STUDY)
    cfg = load_study(path)
    return {(c.problem, c.solver): c.hash for c in cfg.cells()}, current_codes(cfg)


def _packages(code: str) -> list[str]:
    return [part.partition("=")[0] for part in code.split("/")[1:]]


def test_cell_hashes_are_those_292f9a6_wrote(tmp_path):
    hashes, _ = _cells(tmp_path)
    assert {k: hashes[k] for k in HASHES_292F9A6} == HASHES_292F9A6
    paper = load_study(ROOT / "analysis" / "studies" / "paper-paths.toml")
    assert {k: c.hash for c in paper.cells() if (k := (c.problem, c.solver)) in PAPER_292F9A6} == (
        PAPER_292F9A6
    )


def test_fingerprints_name_the_packages_292f9a6_named(tmp_path):
    # every solver of planners, plain or polished, on functions and on a scenario: its
    # own package and the problem kind's (a polished one's base is in planners too)
    _, codes = _cells(tmp_path)
    assert len(codes) == 3 * 7
    assert {k: _packages(v) for k, v in codes.items()} == {
        k: ["planners", "scenarios"] for k in codes
    }


def test_a_polished_base_from_another_package_is_named(monkeypatch):
    monkeypatch.syspath_prepend(str(ROOT))
    from examples.my_solver import MySolver

    polished = dataclasses.replace(make_solver("vpso+ipopt"), base=MySolver())
    code = code_fingerprint(polished, problem_kind("function"))
    assert _packages(code) == ["planners", "examples", "scenarios"]
    assert _packages(code_fingerprint(MySolver(), problem_kind("function"))) == [
        "examples",
        "scenarios",
    ]
    sys.modules.pop("examples.my_solver", None)


@dataclass(frozen=True)
class _NotComposite:
    """A solver with a parameter named ``base`` (a PSO it holds) that is not a
    composite: it does not declare the base of a polish."""

    base: object = dataclasses.field(default_factory=lambda: make_solver("pso"))
    name = "not-composite"


def test_a_field_named_base_is_not_a_declared_base():
    # only Polished declares a base: an attribute of that name is not probed for one
    code = code_fingerprint(_NotComposite(), problem_kind("function"))
    assert "planners" not in _packages(code), code  # getattr(solver, "base") named it
