"""Executors by name: a new executor reaches ``--executor NAME`` by one registration, the
built-ins keep their options, and every refusal is one line with exit status 2."""

from __future__ import annotations

from dataclasses import dataclass
from importlib import metadata
from pathlib import Path

import numpy as np
import pytest

from analysis.cli import main
from analysis.harness import (
    EXECUTOR_GROUP,
    Dask,
    Processes,
    Serial,
    executor_for,
    executor_names,
    make_executor,
    read_runs,
    register_executor,
    unregister_executor,
)
from planners import InputError

STUDY = """name = "tiny"
seed = 7
runs = 3
[[problems]]
function = "sphere"
dim = 2
[[solvers]]
name = "pso"
particles = 5
iterations = 4
"""


@dataclass(frozen=True)
class Backwards:
    """A toy executor: every task in this process, the last first; it notes the tasks."""

    seen: list
    slots: int = 1

    def map(self, tasks, run):
        for task in reversed(list(tasks)):
            self.seen.append(task)
            yield run(task)


@pytest.fixture
def toy():
    seen: list = []
    register_executor("backwards", lambda options: Backwards(seen), description="a test")
    yield seen
    unregister_executor("backwards")


def _study(tmp_path: Path, argv: list[str], db: str) -> int:
    (tmp_path / "tiny.toml").write_text(STUDY)
    base = ["study", str(tmp_path / "tiny.toml"), "--db", str(tmp_path / db), "--quiet"]
    return main([*base, "--batch", "1", *argv])


def test_a_registered_executor_runs_a_study_from_the_command_line(toy, tmp_path, capsys):
    assert _study(tmp_path, ["--executor", "backwards"], "toy.db") == 0
    assert len(toy) == 3  # one task a run (--batch 1), all through the toy
    assert _study(tmp_path, ["--workers", "1"], "serial.db") == 0
    capsys.readouterr()
    toy_runs = read_runs(tmp_path / "toy.db").sort_values("run")
    serial_runs = read_runs(tmp_path / "serial.db").sort_values("run")
    # the seeds follow the runs, not the executor nor the order the tasks ran in
    assert list(toy_runs["seed"]) == list(serial_runs["seed"])
    np.testing.assert_array_equal(toy_runs["fun"].to_numpy(), serial_runs["fun"].to_numpy())
    assert "backwards" in executor_names()


def test_the_built_in_names_and_the_old_options():
    assert {"serial", "processes", "dask"} <= set(executor_names())
    assert executor_for(workers=1) == Serial()
    assert executor_for(workers=3) == Processes(3)
    assert executor_for(scheduler="tcp://127.0.0.1:1") == Dask("tcp://127.0.0.1:1")
    assert executor_for(workers=2, scheduler="tcp://h:1") == Dask("tcp://h:1")  # as before
    assert executor_for(name="serial") == Serial()
    assert make_executor("processes", workers=1) == Serial()
    assert make_executor("dask", scheduler="tcp://h:2") == Dask("tcp://h:2")


@pytest.mark.parametrize(
    ("argv", "line"),
    [
        (["--executor", "nope"], "--executor 'nope': no such executor (known: "),
        (["--executor", "serial", "--workers", "2"], "--executor serial: takes no --workers"),
        (["--executor", "dask"], "--executor dask needs --scheduler ADDRESS"),
        (["--executor", "processes", "--scheduler", "tcp://h:1"], "takes no --scheduler"),
    ],
)
def test_a_wrong_choice_is_one_line(argv, line, tmp_path, capsys):
    assert _study(tmp_path, argv, "s.db") == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and line in err, err
    assert not (tmp_path / "s.db").exists()  # refused before anything ran


def test_registration_is_checked():
    with pytest.raises(InputError, match="already registered"):
        register_executor("serial", lambda options: Serial())
    with pytest.raises(InputError, match="unknown options"):
        register_executor("x", lambda options: Serial(), takes=("cores",))
    with pytest.raises(InputError, match="letters, digits"):
        register_executor("a:b", lambda options: Serial())


class _EntryPoints:
    """``metadata.entry_points`` with one published executor added to its group."""

    def __init__(self, real, published):
        self.real, self.published = real, published

    def __call__(self, **kw):
        if kw.get("group") != EXECUTOR_GROUP:
            return self.real(**kw)
        return [ep for ep in self.published if kw.get("name") in (None, ep.name)]


def test_a_published_executor_is_loaded_when_named(monkeypatch, tmp_path, capsys):
    published = [
        metadata.EntryPoint("toy-serial", "analysis.harness:Serial", EXECUTOR_GROUP),
        metadata.EntryPoint("broken", "no_such_module_here:make", EXECUTOR_GROUP),
    ]
    monkeypatch.setattr(metadata, "entry_points", _EntryPoints(metadata.entry_points, published))
    try:
        assert _study(tmp_path, ["--executor", "toy-serial"], "p.db") == 0
        assert len(read_runs(tmp_path / "p.db")) == 3
        assert "toy-serial" in executor_names() and "broken" not in executor_names()
        assert _study(tmp_path, ["--executor", "broken"], "b.db") == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and "'broken' (plugin no_such_module_here:make" in err
    finally:
        unregister_executor("toy-serial")


TOY_MODULE = """
class Reversed:
    slots = 1

    def __init__(self, workers=None):
        self.workers = workers

    def map(self, tasks, run):
        for task in reversed(list(tasks)):
            yield run(task)
"""


def test_an_executor_named_by_module_and_class(tmp_path, capsys, monkeypatch):
    (tmp_path / "toy_executor_mod.py").write_text(TOY_MODULE)
    monkeypatch.syspath_prepend(str(tmp_path))
    argv = ["--executor", "toy_executor_mod:Reversed", "--workers", "2"]
    assert _study(tmp_path, argv, "m.db") == 0
    assert sorted(read_runs(tmp_path / "m.db")["run"]) == [0, 1, 2]
    for name, line in [
        ("os:system", "not a class with map(tasks, run)"),
        ("toy_executor_mod:Missing", "not a class with map(tasks, run)"),
        ("no_such_mod_x:Y", "cannot import no_such_mod_x"),
    ]:
        assert _study(tmp_path, ["--executor", name], "x.db") == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and line in err, err
    wrong = ["--executor", "toy_executor_mod:Reversed", "--scheduler", "a"]
    assert _study(tmp_path, wrong, "y.db") == 2
    assert "unexpected keyword argument 'scheduler'" in capsys.readouterr().err


def test_a_number_with_too_many_digits_is_one_line(tmp_path, capsys):
    """Once caught in ``main`` by the text of Python's ValueError; now said where read."""
    huge = "9" * 5000
    (tmp_path / "big.toml").write_text(STUDY.replace("seed = 7", f"seed = {huge}"))
    assert main(["study", str(tmp_path / "big.toml"), "--db", str(tmp_path / "b.db")]) == 2
    study = capsys.readouterr().err
    with pytest.raises(SystemExit) as stop:  # an option's value: argparse's exit
        main(["optimize", "--function", "sphere", "--dim", "2", "--set", f"w={huge}"])
    assert stop.value.code == 2
    option = capsys.readouterr().err
    assert "big.toml: not a study file (ValueError)" in study
    assert "w: VALUE is a number with too many digits, got '9999" in option
    for err in (study, option):
        assert err.count("\n") == 1 and len(err) < 400, err  # one line, not 5000 digits
