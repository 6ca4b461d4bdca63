"""Study files: which problems, which solvers, how many runs, from which master seed.

A study is a TOML file::

    name = "functions-30d"
    seed = 2026            # master seed
    runs = 30              # independent runs per (problem, solver)
    [[problems]]
    function = "rastrigin"
    dim = 30
    instance = 0           # optional
    [[problems]]
    scenario = "paper"     # a library name or a path relative to this file
    fitness = "paper"      # optional, see scenarios.SplinePathProblem
    [[solvers]]
    name = "vpso"          # any registered solver: pso | vpso | pso+ipopt | vpso+ipopt
    label = "vpso"         # optional, defaults to name; must be unique in the study
    particles = 20
    iterations = 1000
    # any other parameter of that solver

Shipped studies live in ``analysis/studies/`` and load by name. Every error is one
line naming the file, the key and the value (:class:`planners.InputError`).
"""

from __future__ import annotations

import hashlib
import json
import tomllib
from dataclasses import dataclass, replace
from importlib import resources
from pathlib import Path
from typing import Any

from planners import InputError, make_solver
from planners.validation import check_keys, fail, integer, string

__all__ = ["StudyConfig", "ProblemSpec", "SolverSpec", "load_study", "list_studies"]

_TOP = {"name", "description", "seed", "runs", "problems", "solvers"}
_FUNCTION_KEYS = {"function", "dim", "instance"}
_SCENARIO_KEYS = {"scenario", "fitness"}


@dataclass(frozen=True)
class ProblemSpec:
    """One problem of a study, in a form a worker process can rebuild it from.

    ``kind`` is ``"function"`` or ``"scenario"``; ``options`` holds the keys of the
    study file (with a scenario path made absolute). ``digest`` fingerprints a
    scenario file's content, so an edited scenario changes the study's hash.
    """

    kind: str
    options: tuple[tuple[str, Any], ...]
    digest: str = ""

    def build(self) -> Any:
        """The :class:`planners.Problem` this spec describes."""
        opts = dict(self.options)
        if self.kind == "function":
            from scenarios import benchmark

            return benchmark(opts["function"], opts["dim"], opts.get("instance", 0))
        from scenarios import SplinePathProblem, load_scenario

        return SplinePathProblem(load_scenario(opts["scenario"]), fitness=opts.get("fitness"))

    def canonical(self) -> dict[str, Any]:
        out = {"kind": self.kind, **dict(self.options)}
        if self.kind == "scenario":
            # The file's content, not where it lives, identifies the problem.
            out["scenario"] = Path(out["scenario"]).name
            out["digest"] = self.digest
        return out


@dataclass(frozen=True)
class SolverSpec:
    """One solver of a study: registered name, unique label and parameters."""

    name: str
    label: str
    params: tuple[tuple[str, Any], ...]

    def build(self) -> Any:
        return make_solver(self.name, **_untuple(dict(self.params)))


@dataclass(frozen=True)
class StudyConfig:
    """A validated study: everything that determines its stored results."""

    name: str
    seed: int
    runs: int
    problems: tuple[ProblemSpec, ...]
    solvers: tuple[SolverSpec, ...]
    problem_names: tuple[str, ...]
    description: str = ""
    source: str = "<string>"

    def canonical(self) -> dict[str, Any]:
        """The configuration as plain data (what the hash is taken of)."""
        solvers = []
        for s in self.solvers:
            solver = s.build()
            full = solver.params() if hasattr(solver, "params") else dict(s.params)
            solvers.append({"name": s.name, "label": s.label, "params": _jsonable(full)})
        return {
            "name": self.name,
            "seed": self.seed,
            "runs": self.runs,
            "problems": [p.canonical() for p in self.problems],
            "problem_names": list(self.problem_names),
            "solvers": solvers,
        }

    @property
    def hash(self) -> str:
        """A short SHA-256 of :meth:`canonical`; the store refuses another one."""
        text = json.dumps(self.canonical(), sort_keys=True)
        return hashlib.sha256(text.encode()).hexdigest()[:16]

    def with_overrides(self, *, runs: int | None = None, iterations: int | None = None):
        """A copy with fewer runs or iterations (for quick reports and smoke tests)."""
        new = self
        if runs is not None:
            new = replace(new, runs=runs)
        if iterations is not None:
            solvers = tuple(
                replace(s, params=_with(s.params, iterations=iterations)) for s in new.solvers
            )
            new = replace(new, solvers=solvers)
        return new


def _with(params: tuple[tuple[str, Any], ...], **changes: Any) -> tuple[tuple[str, Any], ...]:
    return tuple(sorted({**dict(params), **changes}.items()))


def _untuple(params: dict[str, Any]) -> dict[str, Any]:
    return {k: tuple(v) if isinstance(v, list) else v for k, v in params.items()}


def _jsonable(params: dict[str, Any]) -> dict[str, Any]:
    return {k: list(v) if isinstance(v, tuple) else v for k, v in params.items()}


def _freeze(value: Any) -> Any:
    return tuple(value) if isinstance(value, list) else value


def _parse_problem(entry: Any, i: int, where: str, base: Path) -> ProblemSpec:
    prefix = f"problems[{i}]."
    if isinstance(entry, dict) and "function" in entry:
        check_keys(entry, _FUNCTION_KEYS, ("function", "dim"), where, prefix)
        opts = {
            "function": string(entry["function"], where, prefix + "function"),
            "dim": integer(entry["dim"], where, prefix + "dim", minimum=1),
            "instance": integer(entry.get("instance", 0), where, prefix + "instance", minimum=0),
        }
        spec = ProblemSpec("function", tuple(opts.items()))
    elif isinstance(entry, dict) and "scenario" in entry:
        check_keys(entry, _SCENARIO_KEYS, ("scenario",), where, prefix)
        name = string(entry["scenario"], where, prefix + "scenario")
        opts = {"scenario": name}
        if "fitness" in entry:
            opts["fitness"] = string(entry["fitness"], where, prefix + "fitness")
        from scenarios import list_scenarios

        if name in list_scenarios():
            text = resources.files("scenarios").joinpath("library", f"{name}.toml").read_text()
        else:
            path = (base / name).resolve()
            if not path.is_file():
                fail(where, prefix + "scenario", "no library scenario or file of that name", name)
            opts["scenario"] = str(path)
            text = path.read_text()
        digest = hashlib.sha256(text.encode()).hexdigest()[:16]
        spec = ProblemSpec("scenario", tuple(opts.items()), digest)
    else:
        fail(where, f"problems[{i}]", "needs a 'function' or a 'scenario' key", entry)
    try:
        spec.build()
    except InputError as exc:
        raise InputError(f"{where}: problems[{i}]: {exc}") from None
    return spec


def _parse_solver(entry: Any, i: int, where: str) -> SolverSpec:
    prefix = f"solvers[{i}]."
    if not isinstance(entry, dict):
        fail(where, f"solvers[{i}]", "must be a table", entry)
    if "name" not in entry:
        raise InputError(f"{where}: {prefix}name: missing required key")
    name = string(entry["name"], where, prefix + "name")
    label = string(entry.get("label", name), where, prefix + "label")
    params = {k: _freeze(v) for k, v in entry.items() if k not in ("name", "label")}
    spec = SolverSpec(name, label, tuple(sorted(params.items())))
    try:
        spec.build()
    except InputError as exc:
        raise InputError(f"{where}: solvers[{i}]: {exc}") from None
    except TypeError as exc:  # a factory that is not a dataclass rejecting a keyword
        raise InputError(f"{where}: solvers[{i}]: {exc}") from None
    return spec


def parse_study(data: dict[str, Any], where: str, base: Path) -> StudyConfig:
    """Validate a parsed study table. ``base`` resolves relative scenario paths."""
    check_keys(data, _TOP, ("name", "seed", "runs", "problems", "solvers"), where, "")
    name = string(data["name"], where, "name")
    seed = integer(data["seed"], where, "seed", minimum=0)
    runs = integer(data["runs"], where, "runs", minimum=1)
    for key in ("problems", "solvers"):
        if not isinstance(data[key], list) or not data[key]:
            fail(where, key, f"must be a non-empty array of tables ([[{key}]])", data[key])
    problems = tuple(_parse_problem(p, i, where, base) for i, p in enumerate(data["problems"]))
    names = tuple(p.build().name for p in problems)
    for i, n in enumerate(names):
        if n in names[:i]:
            fail(where, f"problems[{i}]", "duplicates an earlier problem", n)
    solvers = tuple(_parse_solver(s, i, where) for i, s in enumerate(data["solvers"]))
    labels = [s.label for s in solvers]
    for i, lab in enumerate(labels):
        if lab in labels[:i]:
            fail(where, f"solvers[{i}].label", "duplicates an earlier solver (set label)", lab)
    description = data.get("description", "")
    if not isinstance(description, str):
        fail(where, "description", "must be a string", description)
    return StudyConfig(name, seed, runs, problems, solvers, names, description, where)


def _studies() -> Any:
    return resources.files("analysis").joinpath("studies")


def list_studies() -> list[str]:
    """Names of the studies shipped with the package."""
    return sorted(p.name[:-5] for p in _studies().iterdir() if p.name.endswith(".toml"))


def load_study(name_or_path: str | Path) -> StudyConfig:
    """Load and validate a study by shipped name or file path."""
    text_name = str(name_or_path)
    path = Path(text_name)
    if not path.is_file() and not text_name.endswith(".toml") and text_name in list_studies():
        res = _studies().joinpath(f"{text_name}.toml")
        where, text, base = f"study:{text_name}", res.read_text(), Path(".")
    else:
        if not path.is_file():
            raise InputError(
                f"{text_name}: no such study file or shipped study "
                f"(shipped: {', '.join(list_studies())})"
            )
        where, base = str(path), path.parent
        try:
            text = path.read_text()
        except OSError as exc:
            raise InputError(f"{path}: cannot read: {exc.strerror}") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"{where}: not valid TOML: {exc}") from None
    return parse_study(data, where, base)
