"""Study files: which problems, which solvers, how many runs, from which master seed.

A study is a TOML file::

    name = "functions-30d"
    seed = 2026            # master seed
    runs = 30              # independent runs per (problem, solver) cell
    max_nfev = 20000       # optional: the same evaluation budget for every solver
    [[problems]]
    function = "rastrigin" # a problem kind's key: function | scenario | bbob | a plugin's
    dim = 30
    instance = 0           # optional
    [[problems]]
    scenario = "paper"     # a library name or a path relative to this file
    [[solvers]]
    name = "vpso"          # any solver name: vpso | de | vpso+ipopt | package.module:Name
    label = "vpso"         # optional, defaults to name; must be unique in the study
    particles = 20
    iterations = 1000      # any other parameter of that solver
    solver_path = ["."]    # optional: where package.module:Name solvers are found
                           # (relative to this file; the study file is then code)
    [[claims]]             # optional: claims with their pre-specified measures, kept
                           # verbatim for the report (analysis.report parses them)
    id = "faster"
    text = "VPSO converges faster than PSO."
    measure = "auc"
    [tracking]             # optional: a stage that flies robots along stored paths
    solver = "vpso+ipopt"  # the label whose paths are tracked (its run 0 keeps figures)
    solvers = ["vpso"]     # optional: more labels whose paths are tracked too
    runs = 1               # the first RUNS runs of every path problem
    safety_fraction = 1.0  # a flight is safe when bodies keep this share of d_safe
    spawn_seeds = 10       # spawn layouts per path
    robots = 6

Problems are parsed by their registered problem kind (:func:`planners.problem_kind`):
``kind = NAME`` names it explicitly, otherwise the kind whose key the entry has, and a
value ``"NAME:rest"`` (``function = "bbob:f3"``) hands ``rest`` to kind ``NAME``.

The unit of configuration is a *cell*, one (problem, solver-with-parameters) pair:
:meth:`StudyConfig.cells` gives each cell's configuration and hash, so a store can grow
by new cells and runs while refusing a cell whose parameters changed. Shipped studies
live in ``analysis/studies/`` and load by name. Every error is one line naming the file,
the key and the value (:class:`planners.InputError`).
"""

from __future__ import annotations

import hashlib
import json
import os
import tomllib
from dataclasses import dataclass, replace
from importlib import resources
from pathlib import Path
from typing import Any

from planners import (
    add_solver_path,
    make_solver,
    params_of,
    problem_kind,
    problem_kinds,
    solver_parameters,
)
from planners.validation import InputError, check_keys, fail, integer, read_limited, shown, string

from ._store_values import MAX_LABEL
from ._trackingfile import TrackingStage, parse_tracking

__all__ = [
    "StudyConfig",
    "ProblemSpec",
    "SolverSpec",
    "TrackingStage",
    "Cell",
    "load_study",
    "list_studies",
    "parse_study",
    "MAX_RUNS",
]

_TOP = {"name", "description", "seed", "runs", "problems", "solvers", "max_nfev", "tracking"}
_TOP |= {"claims", "solver_path"}
#: Most runs per cell a study may ask for (seeds are derived per run up front).
MAX_RUNS = 100_000
#: Longest study file read (bytes).
MAX_STUDY_BYTES = 1 << 20


def _freeze(value: Any) -> Any:
    """A hashable copy of a TOML value (lists become tuples, tables sorted item tuples)."""
    if isinstance(value, list):
        return tuple(_freeze(v) for v in value)
    if isinstance(value, dict):
        return tuple(sorted((k, _freeze(v)) for k, v in value.items()))
    return value


def _thaw(value: Any) -> Any:
    """Plain JSON-able data of a frozen value (tuples become lists)."""
    if isinstance(value, tuple):
        return [_thaw(v) for v in value]
    return value


@dataclass(frozen=True)
class ProblemSpec:
    """One problem of a study, in a form any process can rebuild it from.

    ``kind`` names its registered problem kind, ``options`` are the kind's validated,
    self-contained options (a scenario's file content included) and ``name`` the
    problem's name (its key in the store).
    """

    kind: str
    options: tuple[tuple[str, Any], ...]
    name: str

    def build(self) -> Any:
        """The :class:`planners.Problem` this spec describes."""
        return problem_kind(self.kind).build(dict(self.options))

    def identity(self) -> dict[str, Any]:
        """What identifies the problem in a cell's configuration."""
        kind = problem_kind(self.kind)
        return {
            "kind": self.kind,
            **{k: _thaw(v) for k, v in kind.identity(dict(self.options)).items()},
        }


@dataclass(frozen=True)
class SolverSpec:
    """One solver of a study: its name (any resolvable form), unique label and parameters."""

    name: str
    label: str
    params: tuple[tuple[str, Any], ...]

    def build(self) -> Any:
        return make_solver(self.name, **{k: v for k, v in self.params})

    def full_params(self) -> dict[str, Any]:
        """Every parameter of the built solver, defaults included (what a cell records)."""
        solver = self.build()
        params = params_of(solver, dict(self.params))
        return {k: _thaw(_freeze(v)) for k, v in params.items()}


@dataclass(frozen=True)
class Cell:
    """One (problem, solver) pair of a study with its configuration and hash."""

    problem: str
    solver: str
    config: dict[str, Any]
    hash: str


@dataclass(frozen=True)
class StudyConfig:
    """A validated study: everything that determines its stored results."""

    name: str
    seed: int
    runs: int
    problems: tuple[ProblemSpec, ...]
    solvers: tuple[SolverSpec, ...]
    description: str = ""
    source: str = "<string>"
    max_nfev: int | None = None
    tracking: TrackingStage | None = None
    #: The ``[[claims]]`` tables as JSON text, verbatim ("" when none): the harness runs
    #: studies and knows no claim; the report parses them (``analysis.report``).
    claims: str = ""

    @property
    def problem_names(self) -> tuple[str, ...]:
        return tuple(p.name for p in self.problems)

    def cells(self) -> list[Cell]:
        """Every (problem, solver) cell with its configuration and a short SHA-256 of it."""
        out = []
        solvers = [(s, s.full_params()) for s in self.solvers]
        for p in self.problems:
            ident = p.identity()
            for s, params in solvers:
                config = {
                    "problem": ident,
                    "solver": {"name": s.name, "params": params},
                    "seed": self.seed,
                    "max_nfev": self.max_nfev,
                }
                text = json.dumps(config, sort_keys=True, default=str)
                digest = hashlib.sha256(text.encode()).hexdigest()[:16]
                out.append(Cell(p.name, s.label, config, digest))
        return out

    def with_solver(self, name: str, label: str, **params: Any) -> StudyConfig:
        """A copy with one more solver (validated like a study file's; the study's
        ``max_nfev`` applied as to the others)."""
        entry = {"name": name, "label": label, **params}
        spec = _parse_solver(entry, len(self.solvers), self.source, self.max_nfev)
        if label in {s.label for s in self.solvers}:
            raise InputError(f"{self.source}: solver label {label!r} is already in the study")
        return replace(self, solvers=(*self.solvers, spec))

    def with_overrides(
        self,
        *,
        runs: int | None = None,
        iterations: int | None = None,
        tracking: dict[str, Any] | None = None,
        **params: Any,
    ) -> StudyConfig:
        """A copy with other runs, iterations, solver parameters or tracking settings
        (``tracking``: fields of :class:`TrackingStage`, for quick reports and smoke tests);
        a parameter is set on the solvers that take it and already have a value for it
        (set in the study or by default): an override never switches on an optional stop,
        such as an OMPL planner's ``iterations`` cap; the others keep theirs."""
        new = self if runs is None else replace(self, runs=runs)
        if tracking and new.tracking is not None:
            new = replace(new, tracking=replace(new.tracking, **tracking))
        if iterations is not None:
            params = {"iterations": iterations, **params}
        if not params:
            return new
        solvers = []
        for s in new.solvers:
            own = dict(s.params)
            takes = {
                p.name for p in solver_parameters(s.name) if p.default is not None or p.name in own
            }
            changes = {k: v for k, v in params.items() if k in takes}
            solvers.append(replace(s, params=_with(s.params, **changes)) if changes else s)
        return replace(new, solvers=tuple(solvers))


def _with(params: tuple[tuple[str, Any], ...], **changes: Any) -> tuple[tuple[str, Any], ...]:
    return tuple(sorted({**dict(params), **changes}.items()))


def _kind_of(entry: dict[str, Any], where: str) -> tuple[Any, dict[str, Any]]:
    """The problem kind of a study entry, and the entry as that kind reads it."""
    kinds = problem_kinds()
    if "kind" in entry:
        name = string(entry["kind"], where, "kind")
        kind = problem_kind(name)
        return kind, {k: v for k, v in entry.items() if k != "kind"}
    for kind in kinds.values():
        value = entry.get(kind.key)
        if value is None:
            continue
        prefix, sep, rest = value.partition(":") if isinstance(value, str) else ("", "", "")
        if sep and prefix in kinds and prefix != kind.name:
            other = kinds[prefix]
            moved = {k: v for k, v in entry.items() if k != kind.key}
            return other, {other.key: rest, **moved}
        return kind, entry
    keys = ", ".join(sorted(k.key for k in kinds.values()))
    fail(where, "<entry>", f"needs one of the keys {keys} (or kind = NAME)", entry)


def _parse_problem(entry: Any, i: int, where: str, base: Path) -> ProblemSpec:
    at = f"{where}: problems[{i}]"
    if not isinstance(entry, dict):
        fail(where, f"problems[{i}]", "must be a table", entry)
    kind, entry = _kind_of(entry, at)
    options = kind.parse(entry, at, base)
    spec = ProblemSpec(kind.name, tuple(sorted((k, _freeze(v)) for k, v in options.items())), "")
    try:
        name = str(spec.build().name)
    except InputError as exc:
        raise InputError(f"{at}: {exc}") from None
    return replace(spec, name=name)


def _parse_solver(entry: Any, i: int, where: str, max_nfev: int | None) -> SolverSpec:
    prefix = f"solvers[{i}]."
    if not isinstance(entry, dict):
        fail(where, f"solvers[{i}]", "must be a table", entry)
    if "name" not in entry:
        raise InputError(f"{where}: {prefix}name: missing required key")
    name = string(entry["name"], where, prefix + "name")
    label = string(entry.get("label", name), where, prefix + "label")
    if len(label) > MAX_LABEL:  # a store refuses longer names (every figure draws them)
        fail(where, prefix + "label", f"must be at most {MAX_LABEL} characters", label[:40])
    params = {k: _freeze(v) for k, v in entry.items() if k not in ("name", "label")}
    if max_nfev is not None:
        if "max_nfev" in params and params["max_nfev"] != max_nfev:
            fail(
                where, prefix + "max_nfev", "differs from the study's max_nfev", params["max_nfev"]
            )
        try:
            takes_budget = any(p.name == "max_nfev" for p in solver_parameters(name))
        except InputError as exc:
            raise InputError(f"{where}: solvers[{i}] ({shown(label)}): {exc}") from None
        if takes_budget:  # others are truncated at the budget when stored
            params["max_nfev"] = max_nfev
    spec = SolverSpec(name, label, tuple(sorted(params.items())))
    try:
        spec.build()
    except InputError as exc:
        raise InputError(f"{where}: solvers[{i}] ({shown(label)}): {exc}") from None
    return spec


def _solver_path(dirs: Any, where: str, base: Path) -> None:
    """Directories (relative to the study file) where ``package.module:Name`` solvers are
    found: the file names code to import, like a Python script (see the README)."""
    if not isinstance(dirs, list) or not all(isinstance(d, str) and d for d in dirs):
        fail(where, "solver_path", "must be an array of directory names", dirs)
    try:
        add_solver_path(*[base / d for d in dirs])
    except InputError as exc:
        raise InputError(f"{where}: solver_path: {exc}") from None


def parse_study(data: dict[str, Any], where: str, base: Path) -> StudyConfig:
    """Validate a parsed study table. ``base`` resolves relative file names."""
    check_keys(data, _TOP, ("name", "seed", "runs", "problems", "solvers"), where, "")
    name = string(data["name"], where, "name")
    seed = integer(data["seed"], where, "seed", minimum=0, maximum=2**63 - 1)
    runs = integer(data["runs"], where, "runs", minimum=1, maximum=MAX_RUNS)
    max_nfev = data.get("max_nfev")
    if max_nfev is not None:
        max_nfev = integer(max_nfev, where, "max_nfev", minimum=1, maximum=10**12)
    for key in ("problems", "solvers"):
        if not isinstance(data[key], list) or not data[key]:
            fail(where, key, f"must be a non-empty array of tables ([[{key}]])", data[key])
    _solver_path(data.get("solver_path", []), where, base)
    problems = tuple(_parse_problem(p, i, where, base) for i, p in enumerate(data["problems"]))
    names = [p.name for p in problems]
    for i, n in enumerate(names):
        if n in names[:i]:
            fail(where, f"problems[{i}]", "duplicates an earlier problem", n)
    solvers = tuple(_parse_solver(s, i, where, max_nfev) for i, s in enumerate(data["solvers"]))
    labels = [s.label for s in solvers]
    for i, lab in enumerate(labels):
        if lab in labels[:i]:
            fail(where, f"solvers[{i}].label", "duplicates an earlier solver (set label)", lab)
    description = data.get("description", "")
    if not isinstance(description, str):
        fail(where, "description", "must be a string", description)
    tracking = None
    if "tracking" in data:
        tracking = parse_tracking(data["tracking"], where, labels)
        if not any(_flyable(p.build()) for p in problems):
            fail(where, "tracking", "needs a path problem ([[problems]] scenario = ...)", "")
    claims = ""
    if "claims" in data:  # the report's to read: kept verbatim (JSON), not parsed here
        if not isinstance(data["claims"], list) or not all(
            isinstance(c, dict) for c in data["claims"]
        ):
            fail(where, "claims", "must be an array of tables ([[claims]])", data["claims"])
        claims = json.dumps(data["claims"], sort_keys=True, default=str)
    return StudyConfig(
        name, seed, runs, problems, solvers, description, where, max_nfev, tracking, claims
    )


def _flyable(problem: Any) -> bool:
    """A problem the tracking stage can fly along (as ``_stages`` tells it: it declares
    :class:`scenarios.PathProblem`)."""
    from scenarios import PathProblem

    return isinstance(problem, PathProblem)


def _studies() -> Any:
    return resources.files("analysis").joinpath("studies")


def list_studies() -> list[str]:
    """Names of the studies shipped with the package."""
    return sorted(p.name[:-5] for p in _studies().iterdir() if p.name.endswith(".toml"))


def _read_text(path: Path) -> str:
    try:
        return read_limited(path, MAX_STUDY_BYTES, "study file").decode("utf-8-sig")
    except UnicodeDecodeError:
        raise InputError(f"{path}: not UTF-8 text: not a study file") from None


def load_study(name_or_path: str | Path) -> StudyConfig:
    """Load and validate a study by shipped name or file path."""
    text_name = str(name_or_path)
    path = Path(text_name)
    named = os.path.lexists(path)  # a FIFO or /dev/zero too: read_limited says what it is
    # A folder named like a shipped study (a report's output, say) does not hide it.
    shipped = not text_name.endswith(".toml") and (not named or path.is_dir())
    if shipped and text_name in list_studies():
        res = _studies().joinpath(f"{text_name}.toml")
        where, text, base = f"study:{text_name}", res.read_text(encoding="utf-8"), Path(".")
    else:
        if not named:
            raise InputError(
                f"{shown(text_name)}: no such study file or shipped study "
                f"(shipped: {', '.join(list_studies())})"
            )
        where, base, text = str(path), path.parent, _read_text(path)
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"{where}: not valid TOML: {exc}") from None
    except (ValueError, RecursionError) as exc:  # huge integers, absurd nesting
        raise InputError(f"{where}: not a study file ({type(exc).__name__})") from None
    return parse_study(data, where, base)
