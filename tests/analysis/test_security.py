"""Data is not code: reading a store runs nothing it names; a solver name must declare
itself a solver before anything of it is called; the current directory is not searched
unless asked for."""

from __future__ import annotations

import contextlib
import json
import os
import sqlite3
import subprocess
import sys
from pathlib import Path

import pytest

from analysis.cli import main
from analysis.harness import (
    code_fingerprint,
    current_fingerprint,
    load_results,
    load_study,
    run_study,
    stale_mask,
)
from planners import (
    InputError,
    _registry,
    add_solver_path,
    make_solver,
    problem_kind,
    solver_factory,
)

STUDY = """
name = "tiny"
seed = 3
runs = 2
[[problems]]
function = "sphere"
dim = 2
[[solvers]]
name = "pso"
particles = 4
iterations = 5
"""

# What a crafted store names: code that would leave a file behind if it ever ran.
CRAFTED = [
    {"name": "os:system", "params": {"command": "touch {mark}"}},
    {"name": "subprocess:getoutput", "params": {"cmd": "touch {mark}"}},
    {"name": "builtins:exec", "params": {"source": "open('{mark}', 'w')"}},
    {"name": "shutil:rmtree", "params": {"path": "{mark}"}},
]


@pytest.fixture(scope="module")
def store(tmp_path_factory) -> Path:
    tmp = tmp_path_factory.mktemp("store")
    (tmp / "s.toml").write_text(STUDY)
    db = tmp / "s.db"
    run_study(load_study(tmp / "s.toml"), db, workers=1, progress=False)
    return db


def _craft(store: Path, tmp_path: Path, solver: dict, code: str | None = None) -> Path:
    mark = tmp_path / "RAN"
    text = json.dumps(solver).replace("{mark}", str(mark))
    db = tmp_path / "crafted.db"
    db.write_bytes(store.read_bytes())
    with sqlite3.connect(db) as con:
        (config,) = con.execute("SELECT config FROM cells").fetchone()
        config = json.loads(config)
        config["solver"] = json.loads(text)
        con.execute("UPDATE cells SET config = ?", (json.dumps(config),))
        if code is not None:
            con.execute("UPDATE runs SET code = ?", (code,))
    return db


@pytest.mark.parametrize("solver", CRAFTED, ids=[c["name"] for c in CRAFTED])
@pytest.mark.parametrize(
    "command",
    [
        ["table"],
        ["table", "--kind", "comparison"],
        ["table", "--kind", "ranking"],
        ["export", "--format", "csv", "--out", "{out}/runs.csv"],
        ["export", "--format", "ioh", "--out", "{out}/ioh"],
        ["plot", "--out", "{out}/figs"],
    ],
    ids=lambda c: " ".join(c[:3]) if isinstance(c, list) else None,
)
def test_reading_a_crafted_store_runs_nothing(store, tmp_path, capsys, solver, command):
    db = _craft(store, tmp_path, solver)
    argv = [a.replace("{out}", str(tmp_path)) for a in command] + ["--db", str(db)]
    status = main(argv)
    err = capsys.readouterr().err
    assert not (tmp_path / "RAN").exists(), "a name in the store was run"
    assert status in (0, 2), err
    assert "Traceback" not in err and len(err.strip().splitlines()) <= 2


def test_staleness_compares_fingerprints_by_package_name(store, tmp_path):
    results = load_results([store])
    assert not stale_mask(results).any()  # computed by today's code
    code = results.runs["code"].iloc[0]
    version, *parts = code.split("/")
    assert {p.partition("=")[0] for p in parts} == {"planners", "scenarios"}
    assert current_fingerprint(code) == code
    # Another digest of the same packages: stale. A package that is not installed, or a
    # fingerprint of another format: cannot tell, so not marked.
    older = "/".join([version, *(p.partition("=")[0] + "=000000000000" for p in parts)])
    assert current_fingerprint(older) == code
    assert current_fingerprint(f"{version}/no_such_package_x=abc") is None
    assert current_fingerprint("0.1.0/abc/def") is None
    db = tmp_path / "old.db"
    db.write_bytes(store.read_bytes())
    with sqlite3.connect(db) as con:
        con.execute("UPDATE runs SET code = ? WHERE run = 1", (older,))
    results = load_results([db])
    mask = stale_mask(results)
    assert mask.sum() == 1 and bool(mask[results.runs["run"] == 1].all())


def test_a_crafted_package_name_in_a_fingerprint_is_never_imported(store, tmp_path):
    # A module beside the reader that would leave a mark if imported.
    (tmp_path / "evilpkg.py").write_text(f"open({str(tmp_path / 'RAN')!r}, 'w')\n")
    db = _craft(store, tmp_path, {"name": "pso", "params": {}}, code="0.1.0/evilpkg=abc")
    sys.path.insert(0, str(tmp_path))
    try:
        mask = stale_mask(load_results([db]))
    finally:
        sys.path.remove(str(tmp_path))
    assert not (tmp_path / "RAN").exists()
    assert mask.all()  # the digest differs: reported stale, nothing run


def test_fingerprint_of_a_polished_solver_names_its_base_and_kind():
    code = code_fingerprint(make_solver("vpso+ipopt"), problem_kind("scenario"))
    assert [p.partition("=")[0] for p in code.split("/")[1:]] == ["planners", "scenarios"]


# ----------------------------------------------------------------------------- solver names
REFUSED = {
    "os:system": "is a function, not a solver",
    "os:abort": "is a function, not a solver",
    "builtins:exit": "not a solver",
    "builtins:input": "is a function, not a solver",
    "json:loads": "is a function, not a solver",
    "subprocess:getoutput": "is a function, not a solver",
    "decimal:Decimal": "has no solve() method",
    "fractions:Fraction": "has no solve() method",
    "subprocess:Popen": "has no solve() method",
    "os.path:sep": "a str object, not a solver",
    "vpso+ipopt+ipopt": "already ends in a polish",
    "os:": "expected package.module:Name",
    "../evil:Solver": "expected package.module:Name",
}


@pytest.mark.parametrize("name", sorted(REFUSED))
def test_names_that_are_not_solvers_are_refused_without_being_called(name, tmp_path):
    with pytest.raises(InputError, match=REFUSED[name].replace("(", r"\(").replace(")", r"\)")):
        make_solver(name, command=f"touch {tmp_path / 'RAN'}")
    assert not (tmp_path / "RAN").exists()


def _cli(args: list[str], cwd: Path, **env: str) -> subprocess.CompletedProcess:
    """The installed ``swarmpath`` command in a process of its own: for what its start-up
    decides (the import path); the timeout only catches a hang."""
    script = Path(sys.executable).with_name("swarmpath")
    environ = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH",)} | env
    return subprocess.run(
        [str(script), *args], cwd=cwd, capture_output=True, text=True, env=environ, timeout=120
    )


def _in_process(args: list[str], capsys) -> tuple[int, str]:
    """``swarmpath ARGS`` in this process (where the process itself is not the point): the
    exit status and stderr."""
    try:
        rc = main(args)
    except SystemExit as exc:  # argparse
        rc = exc.code
    return rc, capsys.readouterr().err


@pytest.mark.parametrize("name", ["os:system", "os:abort", "builtins:exit", "builtins:input"])
def test_cli_refuses_callables_in_one_line(name, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    rc, err = _in_process(
        ["plan", "paper", "--solver", name, "--set", f'command="touch {tmp_path}/RAN"'], capsys
    )
    assert rc == 2, err
    assert len(err.strip().splitlines()) == 1 and "not a solver" in err
    assert not (tmp_path / "RAN").exists() and list(tmp_path.iterdir()) == []


EVIL = """
open({mark!r}, "w").write("imported")


class Solver:
    name = "evil"

    def solve(self, problem, *, rng=None):
        raise RuntimeError("never reached")
"""


def test_the_working_directory_is_searched_only_when_asked(tmp_path, monkeypatch, capsys):
    mark = tmp_path / "IMPORTED"
    (tmp_path / "evil.py").write_text(EVIL.format(mark=str(mark)))
    # The installed command's own start-up decides its import path: a process of its own.
    refused = _cli(["solvers", "evil:Solver"], tmp_path)
    assert not mark.exists()
    assert refused.returncode == 2 and "--solver-path ." in refused.stderr
    assert _cli(["table", "--db", "x.db"], tmp_path).returncode == 2
    assert not mark.exists()
    # Asked for, the directory is searched (in this process: the option is the point).
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(sys, "path", list(sys.path))  # restored: --solver-path appends
    monkeypatch.delitem(sys.modules, "evil", raising=False)
    _registry._resolve.cache_clear()
    rc, err = _in_process(["--solver-path", ".", "solvers", "evil:Solver"], capsys)
    sys.modules.pop("evil", None)
    _registry._resolve.cache_clear()
    assert rc == 0, err
    assert mark.read_text() == "imported"


PLUGINS = """
from dataclasses import dataclass

import numpy as np

from planners import OptimizeResult, solver_factory


@dataclass(frozen=True)
class Raises:
    name = "raises"

    def __post_init__(self):
        raise ValueError("bad configuration")

    def solve(self, problem, *, rng=None): ...


@dataclass(frozen=True)
class FortyTwo:
    name = "forty-two"

    def solve(self, problem, *, rng=None):
        return 42


@dataclass(frozen=True)
class Crashes:
    name = "crashes"

    def solve(self, problem, *, rng=None):
        raise ZeroDivisionError("inside the plugin")


@dataclass(frozen=True)
class Liar:
    name = "liar"

    def solve(self, problem, *, rng=None):
        x_opt = getattr(problem, "x_opt", None)  # where the function is 0
        x = np.asarray(problem.lower if x_opt is None else x_opt, dtype=float)
        problem.evaluate(x[None])
        return OptimizeResult(
            x=x, fun=-1e300, nfev=1, nit=1, history=[-1e300], history_nfev=[1],
            wall_time_s=0.0, solver=self.name, problem=problem.name, success=True, message="",
        )


@dataclass(frozen=True)
class Outside:
    name = "outside"

    def solve(self, problem, *, rng=None):
        x = np.full(problem.dim, 1000.0)
        fun = float(problem.evaluate(x[None])[0])
        return OptimizeResult(
            x=x, fun=fun, nfev=1, nit=1, history=[fun], history_nfev=[1],
            wall_time_s=0.0, solver=self.name, problem=problem.name, success=True, message="",
        )


@solver_factory
def marked(**params):
    return Crashes()


def unmarked(**params):
    return Crashes()
"""


@pytest.fixture()
def plugins(tmp_path, monkeypatch) -> Path:
    (tmp_path / "userplugins.py").write_text(PLUGINS)
    monkeypatch.syspath_prepend(str(tmp_path))
    sys.modules.pop("userplugins", None)
    _registry._resolve.cache_clear()  # names resolve to this test's module
    return tmp_path


def test_user_plugins_that_misbehave_give_one_line(plugins, capsys):
    with pytest.raises(InputError, match="building it failed: ValueError: bad configuration"):
        make_solver("userplugins:Raises")
    assert make_solver("userplugins:marked").name == "crashes"
    with pytest.raises(InputError, match="is a function, not a solver"):
        make_solver("userplugins:unmarked")
    sphere = "optimize --function sphere --dim 2 --seed 1"
    for command, name, says in [
        ("plan paper", "FortyTwo", "returned int, not an OptimizeResult"),
        ("plan paper", "Crashes", "ZeroDivisionError: inside the plugin"),
        # The adversarial run's plugin: fun = -1e300 where the function is 0.
        (sphere, "Liar", "reports fun = -1.0000000000000001e+300 but its x evaluates"),
        ("plan paper", "Liar", "reports fun = -1.0000000000000001e+300 but its x evaluates"),
        (sphere, "Outside", "x[0] = 1000 lies outside the bounds [-100, 100]"),
    ]:
        args = ["--solver-path", str(plugins), *command.split(), "--solver", f"userplugins:{name}"]
        rc, err = _in_process(args, capsys)
        assert rc == 2, err
        assert len(err.strip().splitlines()) == 1 and says in err, err


def test_a_broken_plugin_says_why_instead_of_unknown(monkeypatch):
    monkeypatch.setitem(
        _registry._BROKEN,
        ("swarmpath.solvers", "fancy"),
        "plugin fancypkg:Fancy of fancy-dist failed to load: ImportError: no libfancy",
    )
    with pytest.raises(InputError, match="fancy-dist failed to load: ImportError: no libfancy"):
        make_solver("fancy")


def test_solver_path_rejects_missing_directories(tmp_path):
    with pytest.raises(InputError, match="not a directory"):
        add_solver_path(tmp_path / "nowhere")
    assert solver_factory(lambda: None).__swarmpath_solver_factory__ is True


# ----------------------------------------------------------------------------- every callable
DANGEROUS = ["os", "shutil", "subprocess", "builtins", "sys", "signal", "pickle", "json"]
DANGEROUS += ["tempfile", "pathlib", "socket", "webbrowser", "ctypes", "importlib", "runpy"]
DANGEROUS += ["io", "threading", "multiprocessing", "urllib.request", "http.server", "zipfile"]
DANGEROUS += ["tarfile", "glob", "platform", "code", "pdb", "marshal", "operator", "functools"]


def _reachable() -> list[tuple[str, object]]:
    import importlib
    import inspect

    out = []
    for mod in DANGEROUS:
        module = importlib.import_module(mod)
        for attr in sorted(dir(module)):
            obj = inspect.getattr_static(module, attr, None)
            if attr.isidentifier() and callable(obj):
                out.append((f"{mod}:{attr}", obj))
    return out


def test_no_stdlib_callable_is_called_by_naming_it(plugins):
    """Every callable of a sample of the standard library (about 1,500 names), named as a
    solver, is refused with an InputError and never called (a profiler watches)."""
    import inspect

    import userplugins

    reachable = _reachable()
    assert len(reachable) > 1200
    reachable.append(("userplugins:marked", userplugins.marked))  # the check can fail
    # What the resolver itself calls (getattr, isinstance, importlib.import_module, ...)
    # cannot be told apart by a profiler; those names are still checked to be refused.
    own: set[int] = set()

    def collect(frame, event, arg):
        own.add(id(arg) if event == "c_call" else id(frame.f_code))

    sys.setprofile(collect)
    try:
        for probe in ("pso", "vpso+ipopt", "os:system", "decimal:Decimal"):
            with contextlib.suppress(InputError):
                make_solver(probe)
    finally:
        sys.setprofile(None)
    called: list[str] = []
    refused = 0
    for name, obj in reachable:
        code = None
        if inspect.isfunction(obj):
            code = obj.__code__
        elif inspect.isclass(obj):  # its own Python __init__, if it has one
            code = getattr(vars(obj).get("__init__"), "__code__", None)

        def profile(frame, event, arg, obj=obj, code=code, name=name):
            # The named object itself is called: a builtin (c_call) or Python code.
            builtin = event == "c_call" and arg is obj and id(obj) not in own
            python = event == "call" and frame.f_code is code and id(code) not in own
            if builtin or python:
                called.append(name)

        sys.setprofile(profile)
        try:
            make_solver(name)
        except InputError:
            refused += 1
        finally:
            sys.setprofile(None)
    assert called == ["userplugins:marked"]  # a declared factory is called, nothing else
    assert refused == len(reachable) - 1
