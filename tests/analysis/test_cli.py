"""The command line: summaries, JSON output, one-line errors with exit status 2."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from analysis.cli import main


def test_optimize_writes_json(tmp_path, capsys):
    out = tmp_path / "r.json"
    argv = ["optimize", "--function", "sphere", "--dim", "4", "--solver", "vpso", "--seed", "3"]
    rc = main([*argv, "--iterations", "50", "--json", str(out)])
    assert rc == 0
    assert "vpso on sphere-4d" in capsys.readouterr().out
    data = json.loads(out.read_text())
    assert data["solver"] == "vpso" and data["seed"] == 3 and data["nit"] == 50
    assert len(data["history"]) == 51 and len(data["x"]) == 4
    assert data["params"]["reset_range"] == [0.25, 0.75]


BAD = [
    (["--function", "ackley", "--dim", "3"], "ackley"),
    (["--function", "sphere", "--dim", "0"], "--dim"),
    (["--function", "rosenbrock", "--dim", "1"], "dim must be >= 2"),
    (["--function", "sphere", "--dim", "3", "--particles", "0"], "--particles"),
    (["--function", "sphere", "--dim", "3", "--iterations", "x"], "--iterations"),
    (["--function", "sphere", "--dim", "3", "--c1", "nan"], "--c1"),
    (["--function", "sphere", "--dim", "3", "--w", "-1"], "--w"),
    (["--function", "sphere", "--dim", "3", "--json", "/nonexistent/dir/r.json"], "--json"),
]


@pytest.mark.parametrize(("extra", "needle"), BAD)
def test_bad_input_one_line_exit_2(extra, needle, capsys):
    argv = ["optimize", "--solver", "pso", "--seed", "1", *extra]
    with pytest.raises(SystemExit) as exc:
        rc = main(argv)
        raise SystemExit(rc)
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and needle in err and "Traceback" not in err


def test_reset_range_only_for_vpso(capsys):
    argv = ["optimize", "--function", "sphere", "--dim", "2", "--solver", "pso", "--seed", "1"]
    assert main([*argv, "--reset-range", "0.5:1"]) == 2
    assert "vpso only" in capsys.readouterr().err


def _script() -> str | None:
    beside = Path(sys.executable).parent / "swarmpath"
    return str(beside) if beside.exists() else shutil.which("swarmpath")


@pytest.mark.skipif(_script() is None, reason="console script not installed")
def test_console_script_help():
    out = subprocess.run([_script(), "optimize", "--help"], capture_output=True, text=True)
    assert out.returncode == 0 and "--reset-range" in out.stdout
