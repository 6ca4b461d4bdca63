"""Regression tests of an adversarial review: interrupts, executors, limits, file formats,
outputs that cannot be written, damaged stores, and the one-line error contract."""

from __future__ import annotations

import json
import os
import shlex
import shutil
import signal
import socket
import sqlite3
import subprocess
import sys
import threading
import time
import tracemalloc
import warnings
from contextlib import closing
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from analysis.cli import _options, _solvers, main
from analysis.evidence import slug, unique_slugs
from analysis.harness import (
    MAX_RUNS,
    MAX_WORKERS,
    Processes,
    WorkerLost,
    _executors,
    load_plan,
    load_study,
    read_runs,
    run_study,
)
from planners import InputError, make_solver
from planners.paths import IpoptSettings
from planners.paths._ipopt_guard import interruptible
from planners.tracking import MAX_SPEED, PathReference
from scenarios import _optimum as optimum
from scenarios import _tangent_graph, generate_scenario, scenario_to_toml

ROOT = Path(__file__).resolve().parents[2]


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


FUNCTIONS = """
name = "small"
seed = 4
runs = {runs}
[[problems]]
function = "sphere"
dim = 3
[[solvers]]
name = "pso"
particles = 6
iterations = {iterations}
"""


def _functions(tmp_path: Path, runs: int = 4, iterations: int = 20, name="s.toml") -> Path:
    path = tmp_path / name
    path.write_text(FUNCTIONS.format(runs=runs, iterations=iterations))
    return path


def _untimed(extra):
    """A run's extra without what the clock decides (``*time_s``: the CPU seconds)."""
    return {k: v for k, v in (extra or {}).items() if not k.endswith("time_s")} or None


def _comparable(df: pd.DataFrame) -> pd.DataFrame:
    untimed = df["extra"].map(_untimed)
    return (
        df.drop(columns=["wall_time_s"])
        .assign(extra=untimed)
        .sort_values(["problem", "solver", "run"])
    )


# ----------------------------------------------------------------------------- 1. Ctrl-C
def _ctrl_c() -> None:
    """SIGINT to the main thread (as a terminal's Ctrl-C reaches it)."""
    signal.pthread_kill(threading.main_thread().ident, signal.SIGINT)


def _swallowing_call() -> str:
    """What CasADi does with Ctrl-C during IPOPT: catch the KeyboardInterrupt, go on."""
    try:
        signal.raise_signal(signal.SIGINT)
        time.sleep(0.01)
    except KeyboardInterrupt:
        return "swallowed"
    return "not interrupted"


def test_interruptible_turns_a_swallowed_ctrl_c_into_keyboard_interrupt():
    assert _swallowing_call() == "swallowed"  # the bug: the interrupt is lost
    before = signal.getsignal(signal.SIGINT)
    with pytest.raises(KeyboardInterrupt):
        with interruptible():
            assert _swallowing_call() == "swallowed"
    assert signal.getsignal(signal.SIGINT) is before
    with interruptible():  # no signal: nothing happens
        pass


def test_interruptible_keeps_an_ignored_sigint_ignored_and_other_handlers():
    hits = []
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        with interruptible():
            signal.raise_signal(signal.SIGINT)  # ignored, as in a pool worker
        signal.signal(signal.SIGINT, lambda *a: hits.append(a[0]))
        with interruptible():
            _swallowing_call()
        assert hits == [signal.SIGINT]  # delivered once to the handler that was there
    finally:
        signal.signal(signal.SIGINT, previous)


def test_interruptible_outside_the_main_thread_installs_nothing():
    seen = []

    def body() -> None:
        with interruptible():
            seen.append(signal.getsignal(signal.SIGINT))

    t = threading.Thread(target=body)
    t.start()
    t.join()
    assert seen == [signal.default_int_handler]


def test_ctrl_c_during_a_real_ipopt_solve_raises():
    from planners.paths import path_nlp, polish_path
    from scenarios import SplinePathProblem, load_scenario

    problem = SplinePathProblem(load_scenario("cluttered"))
    settings = IpoptSettings(max_iter=3000, samples_per_segment=40)
    path_nlp(problem, settings)  # built first: the signal comes during IPOPT's iterations
    timer = threading.Timer(0.3, _ctrl_c)
    timer.start()
    t0 = time.process_time()  # CPU: IPOPT stopped, not run on (whatever the machine's load)
    with pytest.raises(KeyboardInterrupt):
        polish_path(problem, problem.straight_line(), settings)
    timer.join()
    assert time.process_time() - t0 < 5


# ----------------------------------------------------------------------------- 2. executors
def test_interrupted_pool_stops_its_workers_at_once():
    # Two workers sleeping 120 s: an interrupt must not wait for them (the bound only tells
    # waiting from not waiting; it holds however busy the machine is).
    results = Processes(2).map([120.0, 120.0, 120.0], time.sleep)
    threading.Timer(1.0, _ctrl_c).start()
    t0 = time.monotonic()
    with pytest.raises(KeyboardInterrupt):
        next(results)
    assert time.monotonic() - t0 < 60


def test_a_pool_task_that_cannot_run_is_one_line():
    with pytest.raises(WorkerLost, match="a task failed in a worker process"):
        list(Processes(2).map(["not a number", "x"], time.sleep))


def test_silent_scheduler_is_refused_on_time(tmp_path, monkeypatch):
    pytest.importorskip("distributed")
    monkeypatch.setattr(_executors, "CONNECT_TIMEOUT_S", 1.0)
    with closing(socket.socket()) as listener:
        listener.bind(("127.0.0.1", 0))
        listener.listen(5)  # accepts, says nothing
        address = f"tcp://127.0.0.1:{listener.getsockname()[1]}"
        cfg = load_study(_functions(tmp_path))
        t0 = time.monotonic()
        with pytest.raises(InputError, match="cannot connect .no answer within 1 s"):
            run_study(cfg, tmp_path / "s.db", scheduler=address, progress=False)
        # A hang catcher: below distributed's own 30 s connect timeout, far above 1 s.
        assert time.monotonic() - t0 < 25


@pytest.fixture
def dask_processes(tmp_path):
    """A ``dask scheduler`` and one ``dask worker`` as processes: (address, procs)."""
    pytest.importorskip("distributed")
    exe = shutil.which("dask") or str(Path(sys.executable).with_name("dask"))
    if not Path(exe).exists():
        pytest.skip("needs the dask command")
    with closing(socket.socket()) as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    address = f"tcp://127.0.0.1:{port}"
    quiet = {"stdout": subprocess.DEVNULL, "stderr": subprocess.DEVNULL}
    sched = subprocess.Popen(
        [exe, "scheduler", "--host", "127.0.0.1", "--port", str(port), "--no-dashboard"], **quiet
    )
    worker = subprocess.Popen(
        [exe, "worker", address, "--nworkers", "1", "--nthreads", "1", "--no-dashboard"],
        env={**os.environ, "PYTHONPATH": str(ROOT)},
        **quiet,
    )
    procs = {"scheduler": sched, "worker": worker}
    yield address, procs
    for p in procs.values():
        p.kill()
        p.wait()


@pytest.mark.parametrize("lost", ["scheduler", "worker"])
def test_dask_failures_are_one_line_and_keep_the_runs(tmp_path, monkeypatch, dask_processes, lost):
    address, procs = dask_processes
    monkeypatch.setattr(_executors, "NO_WORKER_TIMEOUT_S", 3.0)
    cfg = load_study(_functions(tmp_path, runs=12, iterations=3000))
    db = tmp_path / "s.db"
    stored = []

    def after_task(n: int) -> None:
        stored.append(n)
        if len(stored) == 2:
            procs[lost].kill()

    t0 = time.monotonic()
    with pytest.raises(WorkerLost) as info:
        run_study(cfg, db, scheduler=address, batch=1, progress=False, on_task=after_task)
    assert len(str(info.value).splitlines()) == 1
    assert ("no worker" if lost == "worker" else "scheduler") in str(info.value)
    assert time.monotonic() - t0 < 60
    kept = read_runs(db)
    assert 2 <= len(kept) < 12
    whole = tmp_path / "whole.db"
    run_study(cfg, whole, workers=1, progress=False)
    full = _comparable(read_runs(whole)).set_index(["problem", "solver", "run"])
    part = _comparable(kept).set_index(["problem", "solver", "run"])
    pd.testing.assert_frame_equal(part, full.loc[part.index])


# ----------------------------------------------------------------------------- 3. scenarios
SCENARIO_STUDY = """
name = "edited"
seed = 9
runs = 4
[[problems]]
scenario = "scn.toml"
[[solvers]]
name = "pso"
particles = 8
iterations = 10
"""


def test_a_scenario_edited_during_a_study_cannot_reach_it(tmp_path, capsys):
    original = scenario_to_toml(generate_scenario(3, 1, name="scn"))
    edited = scenario_to_toml(generate_scenario(6, 2, name="scn"))
    work, ref = tmp_path / "work", tmp_path / "ref"
    for d in (work, ref):
        d.mkdir()
        (d / "scn.toml").write_text(original)
        (d / "study.toml").write_text(SCENARIO_STUDY)
    cfg = load_study(work / "study.toml")
    (work / "scn.toml").write_text(edited)  # between load_study and the run ...
    run_study(  # ... and after every task, in worker processes that build the problem
        cfg,
        work / "s.db",
        workers=2,
        batch=1,
        progress=False,
        on_task=lambda n: (work / "scn.toml").write_text(edited + "\n# again\n"),
    )
    run_study(load_study(ref / "study.toml"), ref / "s.db", workers=1, progress=False)
    got, want = read_runs(work / "s.db"), read_runs(ref / "s.db")
    assert len(got) == 4
    pd.testing.assert_frame_equal(_comparable(got), _comparable(want))
    # The same command with the edited file is refused, naming the cell.
    with pytest.raises(InputError, match=r"cell \(problem 'scn', solver 'pso'\) is stored"):
        run_study(load_study(work / "study.toml"), work / "s.db", workers=1, progress=False)
    argv = ["study", str(work / "study.toml"), "--db", str(work / "s.db"), "--quiet"]
    assert main(argv) == 2
    assert "cell (problem 'scn', solver 'pso')" in _one_line(capsys)


# ----------------------------------------------------------------------------- 4. limits
def test_runs_beyond_the_limit_are_one_line(tmp_path, capsys):
    study = _functions(tmp_path, runs=10**9)
    assert main(["study", str(study), "--db", str(tmp_path / "s.db")]) == 2
    assert f"runs: must be <= {MAX_RUNS}, got 1000000000" in _one_line(capsys)
    study = _functions(tmp_path, name="ok.toml")
    argv = ["study", str(study), "--db", str(tmp_path / "s.db"), "--quiet", "--runs", "10**9"]
    assert _rc(argv) == 2  # not an integer
    capsys.readouterr()
    argv[-1] = str(10**9)
    assert main(argv) == 2  # an override is checked as the file's value is
    assert f"between 1 and {MAX_RUNS}" in _one_line(capsys)


def test_workers_limit_is_the_same_in_cli_and_library(tmp_path, capsys):
    assert _options.MAX_WORKERS == MAX_WORKERS
    study = _functions(tmp_path)
    argv = ["study", str(study), "--db", str(tmp_path / "s.db"), "--quiet", "--workers"]
    assert _rc([*argv, str(MAX_WORKERS + 1)]) == 2
    assert f"must be <= {MAX_WORKERS}" in _one_line(capsys)
    with pytest.raises(InputError, match=f"between 1 and {MAX_WORKERS}"):
        run_study(load_study(study), tmp_path / "s.db", workers=MAX_WORKERS + 1)


def _scene(n: int, seed: int = 0) -> tuple:
    rng = np.random.default_rng(seed)
    C = np.round(rng.uniform(1, 29, (n, 2)), 2)
    r = np.round(rng.uniform(0.0, 0.5, n), 2)
    return np.array([0.5, 0.5]), np.array([29.5, 29.5]), C, r, 0.1, np.zeros(2), np.full(2, 30.0)


@pytest.mark.parametrize("seed", range(4))
def test_blocked_tangent_graph_is_bit_for_bit_the_same(monkeypatch, seed):
    scene = _scene(12 + 5 * seed, seed)
    whole = optimum.shortest_path(*scene)
    monkeypatch.setattr(_tangent_graph, "BLOCK_PAIRS", 7)  # many tiny blocks
    blocked = optimum.shortest_path(*scene)
    assert blocked.length == whole.length and blocked.n_edges == whole.n_edges
    np.testing.assert_array_equal(blocked.points, whole.points)


def test_exact_optimum_memory_is_bounded(monkeypatch):
    # 100 disks: ~40 000 nodes, each checked against every disk (64 MB at once unblocked).
    monkeypatch.setattr(_tangent_graph, "BLOCK_PAIRS", 1 << 16)
    scene = _scene(100)
    tracemalloc.start()
    try:
        optimum.shortest_path(*scene)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < 40 * 2**20, f"peak {peak / 2**20:.0f} MiB"


@pytest.mark.slow
def test_the_largest_accepted_scenario_fits_in_memory():
    from scenarios._scenario import MAX_OBSTACLES

    rng = np.random.default_rng(0)
    C = rng.uniform(1, 99, (MAX_OBSTACLES, 2))
    r = rng.uniform(0.05, 0.4, MAX_OBSTACLES)
    tracemalloc.start()
    try:
        optimum.shortest_path([0.2, 0.2], [99.8, 99.8], C, r, 0.05, np.zeros(2), np.full(2, 1e2))
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < 1.5 * 2**30


# ----------------------------------------------------------------------------- 6. IPOPT
@pytest.mark.parametrize(
    ("options", "needle"),
    [
        ({"bogus_option": 1}, "bogus_option: not an option swarmpath passes to IPOPT"),
        ({"max_iter": "x"}, "max_iter: must be an integer"),
        ({"max_cpu_time": -1.0}, "max_cpu_time: must be > 0"),
        ({"print_level": 100}, "print_level: must be <= 5"),
        ({"mu_strategy": "bogus"}, "must be one of monotone, adaptive"),
        ({"tol": float("nan")}, "tol: must be finite"),
        ({"max_iter": 10**40}, "integers must lie within"),
        ({"linear_solver": "no-such-solver"}, "mu"),  # refused one way or another
    ],
)
def test_ipopt_options_are_checked_when_the_settings_are_made(options, needle):
    with pytest.raises(InputError) as info:
        make_solver("vpso+ipopt", ipopt_options=options)
    text = str(info.value)
    assert len(text.splitlines()) == 1 and "ipopt_options" in text
    if needle != "mu":
        assert needle in text, text


@pytest.mark.parametrize(
    "value", ["{bogus_option=1}", '{max_iter="x"}', "{max_cpu_time=-1.0}", "{print_level=100}"]
)
def test_ipopt_options_on_the_command_line_are_one_line(value, capsys):
    argv = ["plan", "single-disk", "--solver", "vpso+ipopt", "--iterations", "2"]
    assert _rc([*argv, "--set", f"ipopt_options={value}"]) == 2
    assert "ipopt_options" in _one_line(capsys)
    assert _rc([*argv, "--set", "ipopt_options={tol=nan}"]) == 2
    assert "finite" in _one_line(capsys)


def test_ipopt_options_in_a_study_file(tmp_path, capsys):
    text = """
name = "polished"
seed = 1
runs = 1
[[problems]]
scenario = "single-disk"
[[solvers]]
name = "vpso+ipopt"
particles = 6
iterations = 4
routes = 1
ipopt_options = {mu_strategy = "adaptive", max_iter = 50}
"""
    study = tmp_path / "p.toml"
    study.write_text(text)
    cfg = load_study(study)
    assert dict(cfg.solvers[0].params)["ipopt_options"] == (
        ("max_iter", 50),
        ("mu_strategy", "adaptive"),
    )
    out = run_study(cfg, tmp_path / "p.db", workers=1, progress=False)
    assert out.ran == 1 and out.failed == 0
    study.write_text(text.replace('"adaptive"', '"bogus"'))
    assert main(["study", str(study), "--db", str(tmp_path / "q.db"), "--quiet"]) == 2
    line = _one_line(capsys)
    assert "solvers[0]" in line and "mu_strategy" in line


# ----------------------------------------------------------------------------- 7. plans
@pytest.fixture
def plan_json(tmp_path, capsys) -> Path:
    scn = tmp_path / "scn.toml"
    scn.write_text(scenario_to_toml(generate_scenario(3, 5, name="mine")))
    js = tmp_path / "plan.json"
    argv = ["plan", str(scn), "--solver", "pso", "--iterations", "3", "--json", str(js)]
    assert main(argv) == 0
    capsys.readouterr()
    return js


def _track_refuses(path: Path, capsys, needle: str) -> None:
    assert main(["track", "--path", str(path), "--robots", "2"]) == 2
    line = _one_line(capsys)
    assert needle in line, line


def test_plan_records_a_digest_and_a_changed_scenario_is_refused(plan_json, capsys):
    data = json.loads(plan_json.read_text())
    assert len(data["scenario_digest"]) == 16
    load_plan(plan_json)  # as written: accepted
    scn = plan_json.with_name("scn.toml")
    scn.write_text(scn.read_text().replace("d_safe = 0.6", "d_safe = 0.61"))
    _track_refuses(plan_json, capsys, "has changed since the plan was made")


@pytest.mark.parametrize(
    ("mutate", "needle"),
    [
        (lambda d: {**d, "scenario": "another"}, "disagrees with scenario_source"),
        (lambda d: {**d, "knots": [d["knots"][0], [50.0, 1.0], *d["knots"][2:]]}, "knots[1]"),
        (lambda d: {**d, "tangents": [[1e9, 0.0], *d["tangents"][1:]]}, "tangents[0]"),
        (lambda d: {**d, "scenario_source": "a\x00b.toml"}, "scenario"),
        (lambda d: {**d, "scenario_source": "/dev/zero"}, "not a regular file"),
    ],
)
def test_inconsistent_plans_are_one_line(plan_json, capsys, mutate, needle):
    data = mutate(json.loads(plan_json.read_text()))
    plan_json.write_text(json.dumps(data))
    _track_refuses(plan_json, capsys, needle)


def test_hostile_plan_files_are_one_line(plan_json, capsys):
    text = plan_json.read_text()
    plan_json.write_text(text.replace('"nfev":', '"huge": ' + "9" * 5000 + ', "nfev":'))
    _track_refuses(plan_json, capsys, "not a plan")
    plan_json.write_text("[" * 100_000 + "]" * 100_000)
    _track_refuses(plan_json, capsys, "nested too deeply")
    plan_json.write_text("\ufeff" + text)  # a byte-order mark is fine
    assert main(["track", "--path", str(plan_json), "--robots", "2"]) == 0
    capsys.readouterr()


# ----------------------------------------------------------------------------- 8. outputs
@pytest.fixture
def store(tmp_path) -> Path:
    db = tmp_path / "s.db"
    run_study(load_study(_functions(tmp_path, runs=20)), db, workers=1, progress=False)
    return db


def test_outputs_that_cannot_be_written_are_one_line(tmp_path, store, capsys):
    if not Path("/dev/full").exists():
        pytest.skip("needs /dev/full")
    full = tmp_path / "full.md"
    full.symlink_to("/dev/full")
    assert main(["table", "--db", str(store), "--out", str(full)]) == 2
    assert "No space left" in _one_line(capsys)
    out = tmp_path / "figs"
    out.mkdir()
    for kind in ("convergence", "ecdf", "box"):
        (out / f"{kind}_sphere-3d.png").symlink_to("/dev/full")
    assert main(["plot", "--db", str(store), "--out", str(out)]) == 2
    assert "No space left" in _one_line(capsys)
    png = tmp_path / "p.png"
    png.symlink_to("/dev/full")
    argv = ["plan", "single-disk", "--solver", "pso", "--iterations", "2", "--plot", str(png)]
    assert main(argv) == 2
    assert "cannot write" in _one_line(capsys)


def _without_dac_override(code: str) -> subprocess.CompletedProcess:
    """Run Python code as a user that file permissions bind (root without the override)."""
    cmd = [sys.executable, "-c", code]
    if os.geteuid() == 0:
        capsh = shutil.which("capsh")
        if capsh is None:
            pytest.skip("running as root without capsh: permissions would not apply")
        quoted = " ".join(shlex.quote(c) for c in cmd)
        cmd = [capsh, "--drop=cap_dac_override,cap_dac_read_search", "--", "-c", quoted]
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    return subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=120)


@pytest.mark.parametrize("left_in_wal", [False, True])
def test_a_read_only_store_can_be_read(tmp_path, store, left_in_wal):
    folder = tmp_path / "ro"
    folder.mkdir()
    db = folder / "s.db"
    shutil.copy(store, db)
    if left_in_wal:  # as a killed writer leaves it (no -shm beside it)
        with closing(sqlite3.connect(db)) as con:
            con.execute("PRAGMA journal_mode=WAL")
    db.chmod(0o444)
    folder.chmod(0o555)
    try:
        code = f"from analysis.harness import read_runs; print(len(read_runs({str(db)!r})))"
        done = _without_dac_override(code)
        assert done.returncode == 0, done.stderr
        assert done.stdout.strip() == "20"
        probe = _without_dac_override(f"open({str(folder / 'x')!r}, 'w')")
        assert probe.returncode != 0, "the folder should not be writable here"
    finally:
        folder.chmod(0o755)


def _zero_page(db: Path, table: str, copy: Path) -> Path:
    """A copy of ``db`` with one leaf page of ``table`` overwritten with zeros."""
    with closing(sqlite3.connect(db)) as con:
        pages = [p for (p,) in con.execute(
            "SELECT pageno FROM dbstat WHERE name = ? AND pagetype = 'leaf'", (table,)
        )]  # fmt: skip
        size = con.execute("PRAGMA page_size").fetchone()[0]
    shutil.copy(db, copy)
    with open(copy, "r+b") as f:
        f.seek((pages[len(pages) // 2] - 1) * size)
        f.write(b"\0" * size)
    return copy


@pytest.mark.parametrize("table", ["runs", "history"])
def test_a_damaged_store_is_one_line(tmp_path, store, capsys, table):
    try:
        bad = _zero_page(store, table, tmp_path / "bad.db")
    except sqlite3.OperationalError:
        pytest.skip("this SQLite has no dbstat table")
    study = _functions(tmp_path, runs=20, name="again.toml")
    for argv in (
        ["table", "--db", str(bad)],
        ["plot", "--db", str(bad), "--out", str(tmp_path / "figs")],
        ["study", str(study), "--db", str(bad), "--quiet"],
    ):
        assert main(argv) == 2, argv
        line = _one_line(capsys)
        assert "store" in line and ("malformed" in line or "damaged" in line), line


# ----------------------------------------------------------------------------- 9. small ones
def test_track_speed_has_a_sane_maximum(capsys):
    argv = ["track", "single-disk", "--solver", "pso", "--iterations", "2", "--speed", "1e300"]
    assert main(argv) == 2
    assert f"--speed: at most {MAX_SPEED:g}" in _one_line(capsys)
    with pytest.raises(InputError, match="speed must be <="):
        PathReference.from_points([[0, 0], [1, 0]], speed=2 * MAX_SPEED)
    with pytest.raises(InputError, match="speed must be <="):
        PathReference.from_points([[0, 0], [1e6, 0]], total_time=1.0)


def test_unique_slugs():
    slugs = unique_slugs(["a b", "a_b", "A B", "a b", "x/y", "", "z" * 300])
    assert slugs["a b"] == "a_b" and slugs["a_b"] == "a_b_2" and slugs["A B"] == "A_B_3"
    assert len({s.casefold() for s in slugs.values()}) == len(slugs) == 6
    assert slugs["x/y"] == "x_y" and slugs[""] == "problem"
    assert len(slugs["z" * 300]) <= 80 and slug("z" * 300) == slugs["z" * 300]


def test_warnings_add_no_stderr_lines(monkeypatch, capfd, caplog):
    def noisy(args) -> int:
        np.float64(1e308) * np.float64(10.0)  # RuntimeWarning: overflow
        warnings.warn("a library's warning", UserWarning, stacklevel=1)
        print("listed")
        return 0

    monkeypatch.setattr(_solvers, "_cmd_solvers", noisy)
    assert main(["solvers"]) == 0
    out, err = capfd.readouterr()
    assert out == "listed\n" and err == ""
    assert "overflow" not in caplog.text
    assert main(["-v", "solvers"]) == 0  # shown as log records with -v
    assert "overflow" in caplog.text and "a library's warning" in caplog.text


def test_polish_prints_nothing_on_stderr(capfd):
    argv = ["plan", "single-disk", "--solver", "vpso+ipopt", "--iterations", "3"]
    assert main([*argv, "--set", "routes=1"]) == 0
    assert capfd.readouterr().err == ""


NO_PATH = """
name = "sealed"
bounds = { x = [0.0, 10.0], y = [0.0, 10.0] }
start = [1.0, 1.0]
goal = [9.0, 9.0]
d_safe = 0.5
[[obstacles]]
center = [0.0, 10.0]
radius = 7.5
[[obstacles]]
center = [10.0, 0.0]
radius = 7.5
"""


def test_plan_without_a_feasible_path_warns_once(tmp_path, capsys):
    scn = tmp_path / "sealed.toml"
    scn.write_text(NO_PATH)
    js = tmp_path / "p.json"
    argv = ["plan", str(scn), "--solver", "pso", "--iterations", "2", "--json", str(js)]
    assert main(argv) == 0  # a valid scenario: the plan is made, and says so
    captured = capsys.readouterr()
    line = captured.err.strip()
    assert len(line.splitlines()) == 1 and "warning: no feasible path exists" in line
    assert "optimum none: no feasible path" in captured.out and "nan" not in captured.out
    assert json.loads(js.read_text())["feasible"] is False
