"""IPOPT options come from an allow-list: none names a file, output is bounded (issue 19)."""

from __future__ import annotations

import time

import pytest

from analysis.cli import main
from planners import InputError
from planners.paths import IpoptSettings
from planners.paths._ipopt_guard import ALLOWED_OPTIONS, MAX_PRINT_LEVEL, MAX_SECONDS

#: Options that name a file, load a library or print without bound: never passed on.
REFUSED = [
    ("output_file", "precious.txt"),
    ("option_file_name", "precious.txt"),
    ("hsllib", "precious.so"),
    ("pardisolib", "precious.so"),
    ("file_print_level", 12),
    ("print_options_documentation", "yes"),
    ("print_user_options", "yes"),
    ("print_advanced_options", "yes"),
    ("derivative_test", "second-order"),
    ("print_timing_statistics", "yes"),
    ("Output_File", "precious.txt"),
    ("output_file\nprint_level", "x"),
    ("", 1),
]


def _rc(argv: list[str]) -> int:
    try:
        return main(argv)
    except SystemExit as exc:  # argparse errors
        return int(exc.code)


def _one_line(capsys) -> str:
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err, err
    return lines[0]


def _sample(option) -> list:
    """Valid values of an allowed option: its ends and middle, or each of its choices."""
    if option.kind == "choice":
        return list(option.choices)
    low = option.low
    high = option.high if option.high is not None else (low + 1.0 if option.kind == "real" else 7)
    if option.kind == "int":
        return [int(low), int(high)]
    values = [(low + high) / 2] + ([] if option.open_high else [high])
    return values if option.strict else [low, *values]


@pytest.mark.parametrize("name", sorted(ALLOWED_OPTIONS))
def test_every_allowed_option_is_taken_by_ipopt(name):
    """Each option and value of the table runs in CasADi's IPOPT (the table is not stale)."""
    for value in _sample(ALLOWED_OPTIONS[name]):
        settings = IpoptSettings(ipopt_options={name: value})
        assert dict(settings.ipopt_options)[name] == value


@pytest.mark.parametrize("name", sorted(ALLOWED_OPTIONS))
def test_the_docstring_lists_every_allowed_option(name):
    assert f"``{name}``" in IpoptSettings.__doc__


@pytest.mark.parametrize(("name", "value"), REFUSED)
def test_options_off_the_list_are_refused_by_name(name, value):
    with pytest.raises(InputError) as info:
        IpoptSettings(ipopt_options=((name, value),))
    text = str(info.value)
    assert len(text.splitlines()) == 1
    assert "not an option swarmpath passes to IPOPT" in text
    assert "allowed: accept_every_trial_step," in text and "tol" in text


@pytest.mark.parametrize(
    ("name", "value", "needle"),
    [
        ("print_level", MAX_PRINT_LEVEL + 1, "print_level: must be <= 5"),
        ("print_level", 12, "print_level: must be <= 5"),
        ("print_level", -1, "print_level: must be >= 0"),
        ("max_cpu_time", MAX_SECONDS * 10, "max_cpu_time: must be <= 3600"),
        ("max_wall_time", 0.0, "max_wall_time: must be > 0"),
        ("max_iter", 10**6, "max_iter: must be <= 100000"),
        ("max_iter", 50.0, "max_iter: must be an integer"),
        ("tol", "1e-6", "tol: must be a number"),
        ("tol", 0.0, "tol: must be > 0"),
        ("linear_solver", "ma27", "linear_solver: must be one of mumps, spral"),
        ("linear_solver", "custom", "linear_solver: must be one of mumps, spral"),
        ("nlp_scaling_method", "equilibration-based", "must be one of none, gradient-based"),
        ("obj_scaling_factor", -1.0, "obj_scaling_factor: must be > 0"),
        ("mu_linear_decrease_factor", 1.0, "mu_linear_decrease_factor: must be < 1"),
        ("alpha_for_y", "acceptor", "alpha_for_y: must be one of primal,"),
    ],
)
def test_values_are_checked(name, value, needle):
    with pytest.raises(InputError) as info:
        IpoptSettings(ipopt_options={name: value})
    text = str(info.value)
    assert len(text.splitlines()) == 1 and needle in text, text


def test_reals_given_as_integers_become_floats():
    settings = IpoptSettings(ipopt_options={"tol": 1, "max_iter": 3})
    assert settings.ipopt_options == (("max_iter", 3), ("tol", 1.0))
    assert isinstance(dict(settings.ipopt_options)["tol"], float)


# ----------------------------------------------------------------------------- the CLI
PLAN = ["plan", "single-disk", "--solver", "vpso+ipopt", "--seed", "1", "--iterations", "2"]


def test_output_file_on_the_command_line_leaves_the_file_alone(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    precious = tmp_path / "precious.txt"
    precious.write_text("keep me\n")
    option = 'ipopt_options=[["output_file","precious.txt"]]'
    assert _rc([*PLAN, "--set", option]) == 2
    line = _one_line(capsys)
    assert "output_file" in line and "allowed:" in line and "max_iter" in line
    assert precious.read_text() == "keep me\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["precious.txt"]


def test_output_file_in_a_study_file_leaves_the_file_alone(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    precious = tmp_path / "precious.txt"
    precious.write_text("keep me\n")
    study = tmp_path / "s.toml"
    study.write_text(
        'name = "s"\nseed = 1\nruns = 1\n[[problems]]\nscenario = "single-disk"\n'
        '[[solvers]]\nname = "vpso+ipopt"\nparticles = 4\niterations = 2\n'
        'ipopt_options = {output_file = "precious.txt"}\n'
    )
    assert _rc(["study", str(study), "--db", str(tmp_path / "s.db"), "--quiet"]) == 2
    line = _one_line(capsys)
    assert "solvers[0]" in line and "output_file" in line
    assert precious.read_text() == "keep me\n"
    assert not (tmp_path / "s.db").exists()


def test_print_level_12_is_refused_quickly(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    start = time.process_time()  # CPU: refused before any solve, however busy the machine
    assert _rc([*PLAN, "--set", "ipopt_options={print_level=12}"]) == 2
    took = time.process_time() - start
    assert "print_level: must be <= 5" in _one_line(capsys)
    assert took < 5
    assert list(tmp_path.iterdir()) == []


def test_allowed_options_run(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    option = "ipopt_options={mu_strategy='adaptive', max_iter=50, linear_solver='mumps'}"
    assert _rc([*PLAN, "--set", option, "--set", "routes=1"]) == 0
    assert "vpso+ipopt on single-disk" in capsys.readouterr().out
    assert list(tmp_path.iterdir()) == []
