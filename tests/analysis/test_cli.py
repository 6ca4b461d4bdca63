"""The command line: summaries, JSON output, one-line errors with exit status 2, the
listings (solvers, studies), --version, interrupts and closed pipes."""

from __future__ import annotations

import io
import json
import os
import shutil
import subprocess
import sys
from importlib.metadata import version
from pathlib import Path
from typing import Any

import pytest

from analysis.cli import build_parser, main


def _rc(argv: list[str]) -> int:
    """Exit status of ``swarmpath ARGV`` (argparse errors exit through SystemExit)."""
    try:
        return main(argv)
    except SystemExit as exc:
        return int(exc.code)


def _one_error_line(capsys: pytest.CaptureFixture[str]) -> str:
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "Traceback" not in err, err
    return err


OPTIMIZE = ["optimize", "--function", "sphere", "--dim", "4", "--solver", "vpso", "--seed", "3"]


def test_optimize_writes_json(tmp_path, capsys):
    out = tmp_path / "r.json"
    rc = main([*OPTIMIZE, "--iterations", "50", "--json", str(out)])
    assert rc == 0
    assert "vpso on sphere-4d" in capsys.readouterr().out
    data = json.loads(out.read_text())
    assert data["solver"] == "vpso" and data["seed"] == 3 and data["nit"] == 50
    assert len(data["history"]) == len(data["history_nfev"]) and len(data["x"]) == 4
    assert data["history_nfev"][0] == 1 and data["history_nfev"][-1] == data["nfev"]
    assert data["params"]["reset_range"] == [0.25, 0.75]


def test_optimize_passes_only_the_options_given(tmp_path, capsys):
    """Unset options take the solver's own defaults, read from its dataclass."""
    from planners import solver_parameters

    out = tmp_path / "r.json"
    assert main([*OPTIMIZE, "--iterations", "5", "--w", "0.5", "--json", str(out)]) == 0
    params = json.loads(out.read_text())["params"]
    defaults = {p.name: p.default for p in solver_parameters("vpso")}
    assert params["iterations"] == 5 and params["w"] == 0.5
    assert params["particles"] == defaults["particles"]
    assert params["boundary"] == defaults["boundary"]
    capsys.readouterr()


def test_optimize_accepts_any_registered_name(capsys):
    argv = ["optimize", "--function", "sphere", "--dim", "2", "--seed", "1", "--iterations", "3"]
    assert main([*argv, "--solver", "planners:PSO"]) == 0
    assert "on sphere-2d" in capsys.readouterr().out


BAD = [
    (["--function", "ackley", "--dim", "3"], "ackley"),
    (["--function", "sphere", "--dim", "0"], "--dim"),
    (["--function", "rosenbrock", "--dim", "1"], "dim: must be >= 2"),
    (["--function", "sphere", "--dim", "3", "--particles", "0"], "--particles"),
    (["--function", "sphere", "--dim", "3", "--iterations", "x"], "--iterations"),
    (["--function", "sphere", "--dim", "3", "--c1", "nan"], "--c1"),
    (["--function", "sphere", "--dim", "3", "--w", "-1"], "--w"),
    (["--function", "sphere", "--dim", "3", "--json", "/nonexistent/dir/r.json"], "--json"),
    # absurd sizes: one line from the solver's own range check, never an OverflowError
    (["--function", "sphere", "--dim", "3", "--particles", str(10**22)], "particles"),
    (["--function", "sphere", "--dim", "3", "--iterations", str(10**12)], "iterations"),
    (["--function", "sphere", "--dim", "3", "--max-nfev", "3"], "max_nfev: must be >= 40"),
    (["--function", "sphere", "--dim", "3", "--particles", "9" * 5000], "--particles"),
    (["--function", "sphere", "--dim", str(10**30)], "dim"),
    (["--function", "sphere", "--dim", "3", "--instance", str(10**30)], "instance"),
    (["--function", "sphere", "--dim", "3", "--set", f"particles={10**22}"], "particles"),
    (["--function", "sphere", "--dim", "3", "--json", "a" * 300 + ".json"], "too long"),
    (["--function", "sphere", "--dim", "3", "--set", "name=foo"], "not a solver parameter"),
    (["--function", "sphere", "--dim", "3", "--set", "seed=3"], "--seed"),
    (["--function", "sphere", "--dim", "3", "--set", "x=[1, nan]"], "finite"),
    (["--function", "sphere", "--dim", "3", "--set", "w=0.5\nc1 = 1"], "--set"),
    (["--function", "sphere", "--dim", "3", "--set", "c1=1", "--c1", "2"], "given twice"),
    (["--function", "sphere", "--dim", "3", "--vmax", "1e400"], "--vmax"),
    (["--function", "nope:f3", "--dim", "3"], "nope"),
]


@pytest.mark.parametrize(("extra", "needle"), BAD)
def test_bad_input_one_line_exit_2(extra, needle, capsys):
    argv = ["optimize", "--solver", "pso", "--seed", "1", *extra]
    with pytest.raises(SystemExit) as exc:
        rc = main(argv)
        raise SystemExit(rc)
    assert exc.value.code == 2
    err = _one_error_line(capsys)
    assert needle in err and err.startswith("swarmpath optimize: error: "), err


def test_huge_seed_is_one_line(capsys):
    argv = ["optimize", "--function", "sphere", "--dim", "2", "--solver", "pso"]
    assert _rc([*argv, "--seed", str(2**200)]) == 2
    assert "--seed" in _one_error_line(capsys)


def test_unknown_solver_is_one_line(capsys):
    argv = ["optimize", "--function", "sphere", "--dim", "2", "--seed", "1"]
    assert _rc([*argv, "--solver", "nope"]) == 2
    err = _one_error_line(capsys)
    assert "--solver" in err and "nope" in err
    assert _rc([*argv, "--solver", "no_such_module:Thing"]) == 2
    assert "no_such_module" in _one_error_line(capsys)


def test_reset_range_only_for_vpso(capsys):
    argv = ["optimize", "--function", "sphere", "--dim", "2", "--solver", "pso", "--seed", "1"]
    assert main([*argv, "--reset-range", "0.5:1"]) == 2
    err = _one_error_line(capsys)
    assert "reset_range" in err and "'pso'" in err


def test_function_of_another_problem_kind(capsys):
    """``--function KIND:NAME`` goes through the registered problem kind ``KIND``."""
    from planners import ProblemKind, register_problem_kind
    from scenarios import benchmark

    class Shifted(ProblemKind):
        name = "cli-test-kind"
        key = "function"
        keys = frozenset({"function", "dim", "instance"})

        def parse(self, entry: dict[str, Any], where: str, base: Path) -> dict[str, Any]:
            assert where == "--function" and entry["function"] == "sphere"
            return dict(entry)

        def build(self, options: dict[str, Any]) -> Any:
            return benchmark(options["function"], options["dim"], options["instance"])

    register_problem_kind(Shifted(), overwrite=True)
    argv = ["optimize", "--function", "cli-test-kind:sphere", "--dim", "3", "--instance", "2"]
    assert main([*argv, "--solver", "pso", "--seed", "1", "--iterations", "3"]) == 0
    assert "on sphere-3d" in capsys.readouterr().out


def test_unrecognized_option_is_named_by_its_command(capsys):
    assert _rc(["scenarios", "list", "--obstacles", "3"]) == 2
    assert _one_error_line(capsys).startswith("swarmpath scenarios list: error: ")


def test_version(capsys):
    assert _rc(["--version"]) == 0
    assert capsys.readouterr().out.strip() == f"swarmpath {version('swarmpath')}"


def test_solvers_lists_every_solver(capsys):
    from planners import solver_names

    assert main(["solvers"]) == 0
    lines = capsys.readouterr().out.splitlines()
    for name in solver_names():
        assert any(line.startswith(name + " ") for line in lines), name


def test_solvers_shows_a_composite_with_its_defaults(capsys):
    from planners import solver_parameters

    assert main(["solvers", "vpso+ipopt"]) == 0
    out = capsys.readouterr().out
    assert out.startswith("vpso+ipopt: ")
    rows = {line.split()[0]: line.split() for line in out.splitlines()[1:] if line.strip()}
    for p in solver_parameters("vpso+ipopt"):
        assert p.name in rows, p.name
    assert rows["iterations"][1] == "100" and rows["iterations"][3] == "--iterations"
    assert rows["max_iter"][1:] == ["200", "ipopt", "--set", "IPOPT", "iterations", "per", "solve."]
    assert rows["particles"][2] == "vpso"


def test_solvers_name_describes_every_parameter(capsys):
    """Each parameter row ends in the first sentence of its docstring entry (base solver and
    polish settings), wrapped under a 'meaning' column."""
    from planners import solver_parameters

    assert main(["solvers", "vpso+ipopt"]) == 0
    lines = capsys.readouterr().out.splitlines()
    head = next(i for i, line in enumerate(lines) if line.split()[:1] == ["parameter"])
    assert lines[head].split() == ["parameter", "default", "part", "option", "meaning"]
    column = lines[head].index("meaning")
    text: dict[str, str] = {}
    name = ""
    for line in lines[head + 1 :]:
        if not line.startswith("  "):
            break
        if line[2:column].strip():
            name = line.split()[0]
        text[name] = (text.get(name, "") + " " + line[column:].strip()).strip()
    for p in solver_parameters("vpso+ipopt"):
        assert text[p.name], p.name  # no parameter without a description
    assert text["capacity"] == "Most certification points per polish."
    assert text["length_nodes"] == "Gauss-Legendre nodes per segment of the length objective."
    assert text["ipopt_options"].startswith("Further IPOPT options, e.g. ((")
    assert text["boundary"] == "How positions that leave the box are handled, see apply_bounds."
    assert text["c2"] == text["c1"]  # "c1, c2 : float" documents both


def test_solvers_by_module_name_and_unknown(capsys):
    assert main(["solvers", "planners:VPSO"]) == 0
    assert "reset_range" in capsys.readouterr().out
    assert main(["solvers", "nope"]) == 2
    assert "unknown solver 'nope'" in _one_error_line(capsys)


def test_studies_lists_the_shipped_studies(capsys):
    from analysis.harness import list_studies

    assert main(["studies"]) == 0
    out = capsys.readouterr().out
    for name in list_studies():
        assert any(line.startswith(name + " ") for line in out.splitlines()), name
    assert "Figure 1" in out  # paper-functions' description


def test_studies_name_shows_one_study(capsys):
    from analysis.harness import load_study

    assert main(["studies", "paper-paths"]) == 0
    out = capsys.readouterr().out
    cfg = load_study("paper-paths")
    assert out.startswith("paper-paths (study:paper-paths)")
    assert f"seed {cfg.seed}; {cfg.runs} runs per (problem, solver) cell" in out
    assert "budget: each solver's own iterations" in out
    cells = len(cfg.problems) * len(cfg.solvers)
    assert f"{cells} cells, {cells * cfg.runs} runs" in out
    lines = out.splitlines()
    for p in cfg.problems:
        assert any(line.split()[:1] == [p.name] for line in lines), p.name
    assert 'fitness = "feasible-first"' in out
    assert any(line.split() == ["bitstar-0.1s", "(ompl-bitstar)", "time_limit", "=", "0.1"]
               for line in lines)  # fmt: skip
    assert any(line.split() == ["vpso+ipopt", "defaults"] for line in lines)
    assert "tracking: none" in out and "claims: 1 (collision-free)" in out


def test_studies_name_shows_budget_tracking_and_grammar(capsys, tmp_path):
    assert main(["studies", "paper-tracking"]) == 0
    out = " ".join(capsys.readouterr().out.split())
    assert (
        "tracking: the paths of vpso+ipopt, graph+ipopt, vpso, bitstar-1s, 5 runs per problem, "
        "10 spawn layouts each" in out
    )
    assert "6 robots, speed 1, robot radius 0.05, spawn radius 0.35" in out
    assert main(["studies", "baselines-10d"]) == 0
    out = capsys.readouterr().out
    assert "budget: 10000 evaluations per run for every solver" in out and "claims: 0" in out
    study = tmp_path / "one.toml"
    study.write_text(
        'name = "one"\nseed = 1\nruns = 1\n[[problems]]\nfunction = "sphere"\ndim = 2\n'
        '[[solvers]]\nname = "pso"\n'
    )
    assert main(["studies", str(study)]) == 0  # a study file too
    out = capsys.readouterr().out
    assert "1 run per (problem, solver) cell" in out and "1 cell, 1 run" in out


def test_studies_unknown_name_is_one_line(capsys):
    assert main(["studies", "nope"]) == 2
    assert "'nope': no such study file or shipped study" in _one_error_line(capsys)


def test_interrupt_exits_130(monkeypatch, capsys):
    from analysis.cli import _solvers

    def interrupted(args: Any) -> int:
        raise KeyboardInterrupt

    monkeypatch.setattr(_solvers, "_cmd_solvers", interrupted)
    assert main(["solvers"]) == 130
    assert _one_error_line(capsys) == "swarmpath solvers: interrupted"


class _ClosedPipe(io.TextIOBase):
    """A stdout whose reader has gone (``| head`` after its first line)."""

    def write(self, text: str) -> int:
        raise BrokenPipeError(32, "Broken pipe")

    def flush(self) -> None:
        raise BrokenPipeError(32, "Broken pipe")


def test_broken_pipe_in_process_is_quiet(monkeypatch, capsys):
    monkeypatch.setattr(sys, "stdout", _ClosedPipe())
    assert main(["solvers"]) == 141
    assert capsys.readouterr().err == ""


def _script() -> str | None:
    beside = Path(sys.executable).parent / "swarmpath"
    return str(beside) if beside.exists() else shutil.which("swarmpath")


needs_script = pytest.mark.skipif(_script() is None, reason="console script not installed")


@needs_script
def test_console_script_help():
    out = subprocess.run([_script(), "optimize", "--help"], capture_output=True, text=True)
    assert out.returncode == 0 and "--reset-range" in out.stdout


@needs_script
@pytest.mark.skipif(shutil.which("head") is None, reason="no head")
def test_console_script_into_head_is_quiet():
    cmd = f"'{_script()}' scenarios list | head -1"
    out = subprocess.run(cmd, shell=True, capture_output=True, text=True)
    assert out.returncode == 0 and out.stderr == ""
    assert out.stdout.startswith("name")


@needs_script
@pytest.mark.parametrize("argv", [["scenarios", "list"], ["solvers"], ["optimize", "--help"]])
def test_console_script_into_a_closed_pipe_is_quiet(argv):
    """The reader is gone before the first write: every write fails with EPIPE."""
    read, write = os.pipe()
    os.close(read)
    try:
        out = subprocess.run([_script(), *argv], stdout=write, stderr=subprocess.PIPE)
    finally:
        os.close(write)
    assert out.stderr == b""
    assert out.returncode in (0, 141)


def test_build_parser_has_every_command():
    import argparse

    parser = build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    assert set(sub.choices) == {
        "optimize",
        "plan",
        "track",
        "scenarios",
        "solvers",
        "studies",
        "study",
        "table",
        "plot",
        "export",
        "report",
    }


def test_plan_help_explains_every_fitness(capsys):
    from scenarios import FITNESSES

    assert _rc(["plan", "--help"]) == 0
    text = " ".join(capsys.readouterr().out.split())
    for name in FITNESSES:
        assert f"{name}: " in text, name  # one clause per choice
    assert "feasible-first: any feasible path beats any infeasible one" in text
