"""Fuzzing the command line: every numeric option of optimize, plan, track, scenarios
generate and study, and the three file formats (study TOML, scenario TOML, plan JSON).

The contract under test: a command exits 0, or 2 with exactly one line on stderr, never a
traceback, and each case ends within a bound on its CPU time (this process's and its
children's: a wall-clock bound fails on a loaded machine, where the other core is busy).
Valid values are kept small (few iterations and particles), so that what hypothesis finds
valid also runs fast; the invalid ones are huge integers, non-finite and subnormal floats,
junk text.
"""

from __future__ import annotations

import itertools
import json
import os
from pathlib import Path

import pytest
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from analysis.cli import main

#: CPU seconds one command may take, its worker processes included (the valid cases take
#: well under one; the bound catches a runaway, not a slow machine).
CPU_LIMIT = 10.0

OPTIONS = settings(
    max_examples=40,
    deadline=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)
FILES = settings(
    max_examples=40,
    deadline=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)

_JUNK = ["", " ", "abc", "1e", "--", "0x10", "1_0", "١٢", "nan", "-nan", "inf", "-inf", "1e999"]
_JUNK += ["-1e999", "1e-400", "5e-324", "-0", "-0.0", "1/2", "[1, 2]", "{}", "true", "\x00"]
_JUNK += ["9" * 5000, "-" + "9" * 5000, str(2**63), str(-(2**63)), str(2**128), "1e308"]

#: Text for an integer option: small valid ones, edge and huge integers, junk.
INTS = st.one_of(
    st.integers(-3, 4).map(str),
    st.integers(10**8, 10**40).map(str),
    st.integers(-(10**40), -(10**8)).map(str),
    st.sampled_from(_JUNK),
)
#: Text for a real option: ordinary values, edge and huge floats, junk.
FLOATS = st.one_of(
    st.sampled_from(["0", "0.5", "1", "2", "-1", "1e300", "-1e300", "1e-300", "3e-320"]),
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
    st.integers(10**300, 10**400).map(str),
    st.sampled_from(_JUNK),
)
#: A TOML value for --set KEY=VALUE.
TOML_VALUES = st.one_of(
    INTS,
    FLOATS,
    st.sampled_from(["[0.9, 0.4]", "[1e999, 0]", "[]", "[[1]]", '"x"', "{a = 1}", "1e309"]),
)


def _cpu() -> float:
    """CPU seconds of this process and of its children that have ended (a study's workers)."""
    t = os.times()
    return t.user + t.system + t.children_user + t.children_system


def _run(argv: list[str], capsys) -> tuple[int, str]:
    """Exit status and stderr of ``swarmpath ARGV`` run in this process, checked."""
    cpu0 = _cpu()
    try:
        rc = main(argv)
    except SystemExit as exc:  # argparse
        rc = 0 if exc.code is None else exc.code
    took = _cpu() - cpu0
    err = capsys.readouterr().err
    assert took < CPU_LIMIT, f"{argv} took {took:.1f} CPU-s"
    assert "Traceback" not in err, (argv, err)
    assert rc in (0, 2), (argv, rc, err)
    if rc == 2:
        assert len(err.strip().splitlines()) == 1, (argv, err)
    return rc, err


# ----------------------------------------------------------------------------- options
OPTIMIZE = {
    "--dim": INTS,
    "--instance": INTS,
    "--seed": INTS,
    "--particles": INTS,
    "--iterations": INTS,
    "--max-nfev": INTS,
    "--w": FLOATS,
    "--c1": FLOATS,
    "--c2": FLOATS,
    "--vmax": FLOATS,
    "--target": FLOATS,
}
PATH_SOLVER = {
    "--seed": INTS,
    "--particles": INTS,
    "--iterations": INTS,
    "--max-nfev": INTS,
    "--w": FLOATS,
    "--c1": FLOATS,
    "--vmax": FLOATS,
    "--target": FLOATS,
}
#: Text for a real option of the simulation: no value that is valid and makes a long run
#: (a speed of 0.001 is a valid flight of hours).
SIM_FLOATS = st.one_of(
    st.sampled_from(["0.05", "0.5", "1", "1e300", "-1", "0", "1e-300", "5e-324"]),
    st.floats(allow_nan=True, allow_infinity=True).filter(lambda x: not 0 < x < 0.05).map(repr),
    st.sampled_from(_JUNK),
)
TRACK = {
    "--robots": INTS,
    "--speed": SIM_FLOATS,
    "--dt": SIM_FLOATS,
    "--kp": SIM_FLOATS,
    "--kd": SIM_FLOATS,
    "--spawn-radius": SIM_FLOATS,
    "--robot-radius": SIM_FLOATS,
}


def _with(base: dict[str, str], option: str, value: str) -> list[str]:
    args = {**base, option: value}
    return [part for item in args.items() for part in item]


@OPTIONS
@given(option=st.sampled_from(sorted(OPTIMIZE)), data=st.data())
def test_optimize_options(option, data, capsys):
    value = data.draw(OPTIMIZE[option], label=option)
    base = {"--dim": "3", "--seed": "1", "--particles": "5", "--iterations": "3"}
    _run(["optimize", "--function", "sphere", "--solver", "vpso", *_with(base, option, value)],
         capsys)  # fmt: skip


@OPTIONS
@given(option=st.sampled_from(sorted(PATH_SOLVER)), data=st.data())
def test_plan_options(option, data, capsys):
    value = data.draw(PATH_SOLVER[option], label=option)
    base = {"--particles": "5", "--iterations": "2"}
    _run(["plan", "single-disk", "--solver", "pso", *_with(base, option, value)], capsys)


@OPTIONS
@given(key=st.sampled_from(["w", "c1", "c2", "vmax", "target", "max_nfev"]), value=TOML_VALUES)
def test_plan_set_values(key, value, capsys):
    argv = ["plan", "single-disk", "--solver", "pso", "--particles", "5", "--iterations", "2"]
    _run([*argv, "--set", f"{key}={value}"], capsys)


@OPTIONS
@given(option=st.sampled_from(sorted(TRACK)), data=st.data())
def test_track_options(option, data, capsys):
    value = data.draw(TRACK[option], label=option)
    base = {"--particles": "4", "--iterations": "2", "--robots": "2", "--dt": "0.05"}
    _run(["track", "single-disk", "--solver", "pso", *_with(base, option, value)], capsys)


@OPTIONS
@given(option=st.sampled_from(["--obstacles", "--seed"]), data=st.data())
def test_scenarios_generate_options(option, data, capsys):
    value = data.draw(INTS, label=option)
    _run(["scenarios", "generate", *_with({"--obstacles": "3", "--seed": "1"}, option, value)],
         capsys)  # fmt: skip


TINY_STUDY = """
name = "tiny"
seed = 1
runs = 2
[[problems]]
function = "sphere"
dim = 2
[[solvers]]
name = "pso"
particles = 4
iterations = 3
"""


@pytest.fixture
def places(tmp_path):
    """A fresh file name per example (the store of one example must not refuse the next)."""
    counter = itertools.count()
    return lambda suffix: tmp_path / f"f{next(counter)}{suffix}"


@OPTIONS
@given(option=st.sampled_from(["--workers", "--batch", "--runs", "--iterations"]), data=st.data())
def test_study_options(option, data, capsys, places):
    value = data.draw(INTS, label=option)
    n = _as_int(value)
    if n is not None and option == "--workers" and 1 < n <= 10**6:
        value = "1"  # a valid pool spawns processes: the limits tests cover it
    if n is not None and option in ("--runs", "--iterations") and 5 < n <= 10**5:
        value = "5"  # valid and slow: the limits tests cover it
    study = places(".toml")
    study.write_text(TINY_STUDY)
    base = {"--db": str(places(".db")), "--workers": "1"}
    _run(["study", str(study), "--quiet", *_with(base, option, value)], capsys)


def _as_int(text: str) -> int | None:
    """``text`` as a (short) integer, or None."""
    stripped = text.strip()
    if len(stripped) > 30 or not stripped.lstrip("+-").isdigit() or not stripped.isascii():
        return None
    return int(stripped)


# ----------------------------------------------------------------------------- files
SCENARIO = """name = "fuzz"
description = "d"
bounds = { x = [0.0, 10.0], y = [0.0, 10.0] }
start = [0.5, 0.5]
goal = [9.5, 9.5]
d_safe = 0.6
n_splines = 3

[[obstacles]]
center = [5.0, 5.0]
radius = 1.0

[[obstacles]]
center = [2.0, 7.0]
"""

STUDY = """name = "fuzz"
seed = 3
runs = 2
max_nfev = 500
[[problems]]
function = "rastrigin"
dim = 2
instance = 1
[[problems]]
scenario = "scn.toml"
fitness = "penalty"
[[solvers]]
name = "vpso"
label = "v"
particles = 4
iterations = 3
w = [0.9, 0.4]
reset_range = [0.0, 1.0]
"""

_NUMBER_TOKENS = ["1e999", "-1e999", "nan", "inf", "9" * 5000, str(2**64), "-0", "1e-400"]
_NUMBER_TOKENS += ["0", "-1", "3.5", "1_000", "0x7f", "1e308", "4.9e-324", '"7"', "[]", "{}"]


@st.composite
def mutated(draw, text: str, *, json_like: bool = False) -> bytes:
    """``text`` after a few random edits, as bytes."""
    kind = draw(st.sampled_from(["edits", "edits", "edits", "junk", "nesting", "bom"]))
    if kind == "junk":
        return draw(st.binary(max_size=300))
    if kind == "nesting":
        depth = draw(st.sampled_from([100, 10_000, 200_000]))
        head = "" if json_like else "a = "
        return (head + "[" * depth + "]" * depth).encode()
    out = text
    for _ in range(draw(st.integers(1, 4))):
        op = draw(st.sampled_from(["number", "delete", "insert", "duplicate", "truncate"]))
        if op == "number":
            spots = [i for i, c in enumerate(out) if c.isdigit()]
            if spots:
                i = draw(st.sampled_from(spots))
                j = i
                while j < len(out) and (out[j].isdigit() or out[j] in ".e-"):
                    j += 1
                out = out[:i] + draw(st.sampled_from(_NUMBER_TOKENS)) + out[j:]
        elif op == "delete" and out:
            i = draw(st.integers(0, len(out) - 1))
            out = out[:i] + out[i + draw(st.integers(1, 8)) :]
        elif op == "insert":
            i = draw(st.integers(0, len(out)))
            out = out[:i] + draw(st.text(max_size=8)) + out[i:]
        elif op == "duplicate":
            lines = out.splitlines(keepends=True)
            if lines:
                k = draw(st.integers(0, len(lines) - 1))
                out = "".join(lines[: k + 1] + lines[k:])
        elif op == "truncate":
            out = out[: draw(st.integers(0, len(out)))]
    data = out.encode("utf-8", "surrogatepass")
    return (b"\xef\xbb\xbf" + data) if kind == "bom" else data


@FILES
@given(content=mutated(STUDY))
def test_study_files(content, tmp_path, capsys, places):
    (tmp_path / "scn.toml").write_text(SCENARIO)
    study = tmp_path / "fuzz.toml"
    study.write_bytes(content)
    argv = ["study", str(study), "--db", str(places(".db")), "--quiet", "--workers", "1"]
    _run([*argv, "--runs", "1", "--iterations", "2"], capsys)


@FILES
@given(content=mutated(SCENARIO))
def test_scenario_files(content, tmp_path, capsys):
    scn = tmp_path / "fuzz.toml"
    scn.write_bytes(content)
    _run(["plan", str(scn), "--solver", "pso", "--particles", "4", "--iterations", "2"], capsys)


@pytest.fixture(scope="module")
def plan_text(tmp_path_factory) -> str:
    folder = tmp_path_factory.mktemp("plan")
    js = folder / "p.json"
    assert main(["plan", "paper", "--solver", "pso", "--iterations", "2", "--json", str(js)]) == 0
    data = json.loads(js.read_text())
    data["history"] = data["history"][:3]
    return json.dumps(data, indent=1)


@FILES
@given(data=st.data())
def test_plan_files(data, plan_text, tmp_path, capsys):
    content = data.draw(mutated(plan_text, json_like=True))
    js = tmp_path / "fuzz.json"
    js.write_bytes(content)
    _run(["track", "--path", str(js), "--robots", "2", "--dt", "0.1"], capsys)


def test_the_valid_files_pass(tmp_path, capsys, plan_text):
    # The unmutated files are valid: the mutations start from working input.
    (tmp_path / "scn.toml").write_text(SCENARIO)
    (tmp_path / "s.toml").write_text(STUDY)
    argv = ["study", str(tmp_path / "s.toml"), "--db", str(tmp_path / "s.db"), "--quiet"]
    assert _run([*argv, "--workers", "1", "--runs", "1"], capsys)[0] == 0
    argv = ["plan", str(tmp_path / "scn.toml"), "--solver", "pso", "--iterations", "2"]
    assert _run(argv, capsys)[0] == 0
    js = tmp_path / "p.json"
    js.write_text(plan_text)
    assert _run(["track", "--path", str(js), "--robots", "2"], capsys)[0] == 0
    capsys.readouterr()
    assert Path(js).exists()


# ----------------------------------------------------------------------------- IPOPT options
#: Options that name a file, load a library or print without bound (all refused).
_FILE_OPTIONS = ["output_file", "option_file_name", "hsllib", "pardisolib", "file_print_level"]
_FILE_OPTIONS += ["print_options_documentation", "print_user_options", "derivative_test"]
_FILE_OPTIONS += ["print_timing_statistics", "print_info_string", "Output_File", "output_file "]


def _ipopt_names() -> st.SearchStrategy[str]:
    from planners.paths._ipopt_guard import ALLOWED_OPTIONS

    return st.one_of(
        st.sampled_from(sorted(ALLOWED_OPTIONS)),
        st.sampled_from(_FILE_OPTIONS),
        st.text(alphabet=st.characters(codec="utf-8"), min_size=0, max_size=12),
    )


#: A TOML value for an IPOPT option: numbers, the strings its options take, file names.
IPOPT_VALUES = st.one_of(
    TOML_VALUES,
    st.sampled_from(['"precious.txt"', '"../precious.txt"', '"/dev/null"', '"yes"', '"no"']),
    st.sampled_from(['"mumps"', '"spral"', '"ma27"', '"adaptive"', '"limited-memory"', "12"]),
)


@pytest.fixture
def sandbox(tmp_path, monkeypatch):
    """A working directory holding one precious file; returns a check that nothing in it
    changed."""
    folder = tmp_path / "cwd"
    folder.mkdir()
    precious = folder / "precious.txt"
    precious.write_text("keep me\n")
    monkeypatch.chdir(folder)

    def untouched() -> None:
        assert precious.read_text() == "keep me\n"
        assert sorted(p.name for p in tmp_path.rglob("*")) == ["cwd", "precious.txt"]

    return untouched


@st.composite
def _valid_ipopt_option(draw) -> tuple[str, str]:
    """An allowed option and a value within its range, as TOML."""
    from planners.paths._ipopt_guard import ALLOWED_OPTIONS

    name = draw(st.sampled_from(sorted(ALLOWED_OPTIONS)))
    option = ALLOWED_OPTIONS[name]
    if option.kind == "choice":
        return name, json.dumps(draw(st.sampled_from(option.choices)))
    low = option.low
    if option.kind == "int":
        return name, str(draw(st.integers(int(low), min(int(option.high), int(low) + 20))))
    high = option.high if option.high is not None else max(10.0 * low, 1.0)
    x = draw(st.floats(low, high, exclude_min=option.strict, exclude_max=option.open_high))
    return name, repr(x)


IPOPT = settings(OPTIONS, max_examples=20)


@IPOPT
@given(
    pair=st.one_of(_valid_ipopt_option(), st.tuples(_ipopt_names(), IPOPT_VALUES)),
)
def test_ipopt_options(pair, capsys, sandbox):
    """An IPOPT option runs or is one line; none writes a file or prints without bound."""
    name, value = pair
    argv = ["plan", "single-disk", "--solver", "vpso+ipopt", "--particles", "4"]
    argv += ["--iterations", "2", "--set", "routes=1", "--set", "rounds=1"]
    option = f"ipopt_options={{{json.dumps(name)} = {value}}}"
    rc, err = _run([*argv, "--set", option], capsys)
    event(f"exit {rc}")  # --hypothesis-show-statistics: how many ran
    if name in _FILE_OPTIONS:
        assert rc == 2, (name, value)
    sandbox()


# ----------------------------------------------------------------------------- track numbers
#: Time steps around the stability limits (about 0.35 for RK4, 0.18 for Euler) and far off.
STEPS = st.one_of(
    st.floats(0.01, 1.2).map(lambda x: f"{x:.4g}"),
    st.sampled_from(["1", "2", "3", "20", "1e30", "0.3515", "0.3516", "0.1772", "0.1773"]),
)
GAINS = st.one_of(st.floats(0.0, 60.0).map(lambda x: f"{x:.3g}"), st.sampled_from(["0", "1e6"]))


@pytest.fixture(scope="module")
def short_plan(tmp_path_factory) -> Path:
    js = tmp_path_factory.mktemp("short") / "p.json"
    argv = ["plan", "single-disk", "--solver", "pso", "--iterations", "2", "--json", str(js)]
    assert main(argv) == 0
    return js


@OPTIONS
@given(
    dt=STEPS,
    method=st.sampled_from(["rk4", "euler"]),
    kp=GAINS,
    kd=GAINS,
    robots=st.integers(1, 6),
)
def test_track_steps_and_gains(dt, method, kp, kd, robots, short_plan, capsys, sandbox):
    """A flight either runs stably (and its errors stay on the map) or is one line."""
    from planners.tracking import TrackingParams, stable_dt

    argv = ["track", "--path", str(short_plan), "--dt", dt, "--method", method]
    argv += ["--kp", kp, "--kd", kd, "--robots", str(robots), "--speed", "3"]
    rc, err = _run(argv, capsys)
    event(f"exit {rc}")
    limit, _ = stable_dt(TrackingParams(k_p=float(kp), k_d=float(kd)), robots, method)
    if float(dt) > limit:
        assert rc == 2 and "stability limit" in err, (argv, limit)
    elif rc == 2:
        assert "diverged" in err or "steps" in err or "settle" in err, err
    sandbox()


# ----------------------------------------------------------------------------- stores
STORE_STUDY = """name = "fuzz-store"
seed = 1
runs = 2
[[problems]]
function = "sphere"
dim = 2
[[problems]]
scenario = "paper"
[[solvers]]
name = "vpso"
particles = 4
iterations = 3
"""

#: Every column of every table of a store.
STORE_COLUMNS = {
    "meta": ["key", "value"],
    "cells": ["problem", "solver", "hash", "kind", "config", "metrics"],
    "runs": ["problem", "solver", "run", "seed", "status", "fun", "f_opt", "nfev", "nit",
             "budget", "wall_time_s", "success", "message", "x", "extra", "initial", "code"],
    "metrics": ["run_id", "name", "value"],
    "history": ["run_id", "point", "nfev", "best"],
}  # fmt: skip
STORE_VALUES = st.one_of(
    st.sampled_from(_JUNK),
    st.sampled_from(["[1,", "[]", "[[1, 2], [3]]", '["a"]', "{}", '{"a": [1]}', "null", "ok"]),
    st.sampled_from(['[{"name": "x", "type": "int"}]', '{"problem": {}, "solver": 1}', "failed"]),
    st.sampled_from([None, 0, 1, -1, 7, 0.5, 2**63 - 1, -(2**63), 1e308, -1e308, b"\x00"]),
    st.floats(allow_nan=False),
    st.integers(-(2**63), 2**63 - 1),
)


@pytest.fixture(scope="module")
def loose_store(tmp_path_factory) -> Path:
    """A store of a function and a path scenario whose tables have no constraints (so that
    any column can be set to anything, NULL included)."""
    import sqlite3
    from contextlib import closing

    folder = tmp_path_factory.mktemp("store")
    (folder / "s.toml").write_text(STORE_STUDY)
    db = folder / "s.db"
    argv = ["study", str(folder / "s.toml"), "--db", str(db), "--quiet", "--workers", "1"]
    assert main(argv) == 0
    with closing(sqlite3.connect(db)) as con, con:
        views = con.execute("SELECT name, sql FROM sqlite_master WHERE type = 'view'").fetchall()
        for name, _ in views:
            con.execute(f"DROP VIEW {name}")
        for table in STORE_COLUMNS:
            con.execute(f"CREATE TABLE loose AS SELECT * FROM {table}")
            con.execute(f"DROP TABLE {table}")
            con.execute(f"ALTER TABLE loose RENAME TO {table}")
        for _, sql in views:
            con.execute(sql)
    return db


#: Stores: every example is a copy of a small store and three fast readers.
STORES = settings(
    max_examples=40,
    deadline=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)


@STORES
@given(
    column=st.sampled_from([(t, c) for t, cols in STORE_COLUMNS.items() for c in cols]),
    row=st.integers(0, 20),
    value=STORE_VALUES,
)
def test_store_columns(loose_store, tmp_path, capsys, places, column, row, value):
    import shutil
    import sqlite3
    from contextlib import closing

    db = places(".db")
    shutil.copy(loose_store, db)
    table, col = column
    with closing(sqlite3.connect(db)) as con, con:
        n = con.execute(f"SELECT count(*) FROM {table}").fetchone()[0]
        pick = f"(SELECT rowid FROM {table} LIMIT 1 OFFSET {row % n})"
        con.execute(f"UPDATE {table} SET {col} = ? WHERE rowid = {pick}", (value,))
    for argv in (
        ["table", "--db", str(db), "--format", "csv"],
        ["table", "--db", str(db), "--kind", "comparison"],
        ["export", "--db", str(db), "--format", "csv", "--out", str(places(".csv"))],
    ):
        rc, _ = _run(argv, capsys)
        assert rc in (0, 2)
