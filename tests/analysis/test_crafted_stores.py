"""Stores edited by hand, damaged or made by a path study, under ``table``, ``plot`` and
``export``: one line naming the store, table, column, row and value (exit 2), or a correct
result; never a traceback."""

from __future__ import annotations

import shutil
import sqlite3
from contextlib import closing
from pathlib import Path

import pytest

from analysis.cli import main
from analysis.harness import load_study, run_study

MIXED = """
name = "crafted"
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
iterations = 5
"""


@pytest.fixture(scope="module")
def base(tmp_path_factory) -> Path:
    """A small store of a function and a path scenario (2 runs each, 5 iterations)."""
    folder = tmp_path_factory.mktemp("base")
    (folder / "s.toml").write_text(MIXED)
    db = folder / "s.db"
    run_study(load_study(folder / "s.toml"), db, workers=1, progress=False)
    return db


def _edited(base: Path, tmp_path: Path, sql: str, *params) -> Path:
    db = tmp_path / "crafted.db"
    shutil.copy(base, db)
    with closing(sqlite3.connect(db)) as con, con:
        con.execute(sql, params)
    return db


def _one_line(capsys) -> str:
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err, err
    return lines[0]


READERS = [
    ["table"],
    ["table", "--kind", "comparison"],
    ["export", "--format", "csv", "--out", "{out}/runs.csv"],
    ["export", "--format", "ioh", "--out", "{out}/ioh"],
    ["plot", "--out", "{out}/figs"],
]


def _read(db: Path, tmp_path: Path, reader: list[str]) -> int:
    argv = [a.format(out=tmp_path) for a in reader]
    return main([argv[0], "--db", str(db), *argv[1:]])


@pytest.mark.parametrize(
    ("sql", "value", "needle"),
    [
        ("UPDATE runs SET fun = ? WHERE id = 1", "abc", "table runs, column fun, row id=1"),
        ("UPDATE runs SET x = ? WHERE id = 2", "[1, ", "table runs, column x, row id=2"),
        ("UPDATE runs SET x = ? WHERE id = 2", '["a"]', "column x"),
        ("UPDATE runs SET seed = ? WHERE id = 1", "abc", "column seed"),
        ("UPDATE runs SET seed = ? WHERE id = 1", "9" * 5000, "column seed"),
        ("UPDATE runs SET initial = ? WHERE id = 1", "[[1, 2], [3]]", "column initial"),
        ("UPDATE runs SET extra = ? WHERE id = 1", "[]", "column extra"),
        ("UPDATE runs SET nfev = ? WHERE id = 1", 1e300, "column nfev"),
        ("UPDATE runs SET status = ? WHERE id = 1", "maybe", "column status"),
        ("UPDATE runs SET problem = ? WHERE id = 1", "nowhere", "no such cell"),
        ("UPDATE cells SET config = ? WHERE rowid = 1", "not json", "table cells, column config"),
        ("UPDATE cells SET metrics = ? WHERE rowid = 1", "{", "table cells, column metrics"),
        ("UPDATE cells SET metrics = ? WHERE rowid = 1", '[{"name": "fun"}]', "column metrics"),
        ("UPDATE metrics SET value = ? WHERE name = 'error'", "abc", "table metrics"),
        ("UPDATE metrics SET value = ? WHERE name = 'feasible'", 7, "table metrics"),
        ("UPDATE history SET nfev = ? WHERE point = 0", "abc", "table history, column nfev"),
        ("UPDATE history SET best = ? WHERE point = 0", b"\x00", "table history, column best"),
        ("UPDATE meta SET value = ? WHERE key = 'name'", b"x", "table meta, column value"),
    ],
)
def test_hand_edited_values_are_one_line(base, tmp_path, capsys, sql, value, needle):
    db = _edited(base, tmp_path, sql, value)
    for reader in READERS:
        assert _read(db, tmp_path, reader) == 2, reader
        line = _one_line(capsys)
        assert str(db) in line and needle in line, (reader, line)


def test_the_unedited_store_reads(base, tmp_path, capsys):
    for reader in READERS:
        assert _read(base, tmp_path, reader) == 0, (reader, capsys.readouterr().err)
    capsys.readouterr()


def test_a_path_store_summary_leaves_text_metrics_out(base, capsys):
    # Issue 24: the route signature (a text metric) was cast to float.
    assert main(["table", "--db", str(base), "--format", "csv"]) == 0
    out = capsys.readouterr().out
    header = out.splitlines()[0].split(",")
    assert "length_median" in header and "feasible_rate" in header
    assert not any(h.startswith("route_") for h in header)
    assert out.count("\npaper,vpso,2,0,") == 1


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


def test_a_damaged_page_is_refused_by_every_reader_as_study_refuses_it(base, tmp_path, capsys):
    # The history is not read by a comparison table: it was read "without complaint".
    try:
        bad = _zero_page(base, "history", tmp_path / "bad.db")
    except sqlite3.OperationalError:
        pytest.skip("this SQLite has no dbstat table")
    for reader in [*READERS, ["table", "--kind", "ranking"]]:
        assert _read(bad, tmp_path, reader) == 2, reader
        line = _one_line(capsys)
        assert f"--db {bad}: damaged study store" in line, (reader, line)


# ----------------------------------------------------------------------------- mixed stores
TWO = """
name = "two"
seed = 1
runs = 2
[[problems]]
function = "sphere"
dim = 2
[[problems]]
function = "rastrigin"
dim = 2
[[solvers]]
name = "pso"
particles = 4
iterations = 3
[[solvers]]
name = "vpso"
particles = 4
iterations = 3
"""

MINE = """
name = "mine"
seed = 2
runs = 2
[[problems]]
function = "sphere"
dim = 2
[[solvers]]
name = "vpso"
label = "mine"
particles = 4
iterations = 3
"""


def _warning(capsys) -> str:
    line = _one_line(capsys)
    assert "warning" in line and "skipped" in line, line
    return line


def test_plot_leaves_out_a_solver_lacking_a_problem_and_draws_the_rest(tmp_path, capsys):
    # Issue 24: the README's own sequence stopped with "aggregated_ecdf: no history of ...".
    db = tmp_path / "f.db"
    for name, text in (("two.toml", TWO), ("mine.toml", MINE)):
        (tmp_path / name).write_text(text)
        run_study(load_study(tmp_path / name), db, workers=1, progress=False)
    out = tmp_path / "figs"
    assert main(["plot", "--db", str(db), "--out", str(out)]) == 0
    line = _warning(capsys)
    assert str(db) in line and "ecdf_all_problems" in line and "'mine'" in line, line
    assert (out / "ecdf_all_problems.png").exists() and (out / "ecdf_sphere-2d.png").exists()


def test_plot_skips_figures_of_a_planner_without_a_finite_value(base, tmp_path, capsys):
    # Issue 24: "ecdf_plot: targets must be a non-empty list of numbers, got [... nan]".
    db = _edited(
        base,
        tmp_path,
        "UPDATE history SET best = 9e999 WHERE run_id IN (SELECT id FROM runs WHERE problem = ?)",
        "paper",
    )
    out = tmp_path / "figs"
    assert main(["plot", "--db", str(db), "--out", str(out)]) == 0
    line = _warning(capsys)
    assert str(db) in line and "ecdf of 'paper'" in line, line
    assert (out / "ecdf_sphere-2d.png").exists() and (out / "box_paper.png").exists()
    assert not (out / "ecdf_paper.png").exists()


def test_ioh_export_skips_cells_whose_history_it_cannot_hold(base, tmp_path, capsys):
    # Issue 24: "history: nfev must be evaluation counts >= 1", naming no store or solver.
    db = _edited(
        base,
        tmp_path,
        "UPDATE history SET nfev = 0 WHERE run_id IN (SELECT id FROM runs WHERE problem = ?)",
        "paper",
    )
    out = tmp_path / "ioh"
    assert main(["export", "--db", str(db), "--out", str(out)]) == 0
    line = _warning(capsys)
    assert str(db) in line and "solver 'vpso' on 'paper'" in line, line
    files = [p.name for p in out.rglob("*.json")]
    assert len(files) == 1 and "sphere" in files[0], files


def test_empty_targets_are_refused(base, tmp_path, capsys):
    argv = ["plot", "--db", str(base), "--out", str(tmp_path / "figs"), "--targets", ""]
    assert main(argv) == 2
    assert "--targets" in _one_line(capsys)


def test_tracking_rows_are_checked(base, tmp_path):
    from analysis.harness import read_tracking
    from planners import InputError

    insert = "INSERT INTO tracking VALUES ('paper', 'vpso', 0, 0, ?)"
    good = _edited(base, tmp_path, insert, '{"rms": 0.1, "collided": false}')
    flights = read_tracking(good)
    assert list(flights.columns) == ["problem", "solver", "run", "spawn", "rms", "collided"]
    for row in ("not json", "[1]", '{"rms": [1, 2]}'):
        bad = _edited(base, tmp_path, insert, row)
        with pytest.raises(InputError, match=r"table tracking, column row, row rowid=1"):
            read_tracking(bad)


def test_a_store_bringing_its_own_views_is_refused(base, tmp_path, capsys):
    # A view is SQL in the store: one that never ends would hang a reader that used it.
    # Readers never use the views, and a view that is not ours is refused (issue 29).
    db = _edited(base, tmp_path, "DROP VIEW history_rows")
    with closing(sqlite3.connect(db)) as con, con:
        con.execute(
            "CREATE VIEW history_rows AS WITH RECURSIVE n(i) AS (SELECT 0 UNION ALL "
            "SELECT i + 1 FROM n) SELECT 'p' AS problem, 's' AS solver, i AS run, i AS point, "
            "i AS nfev, 1.0 AS best FROM n"
        )
    for reader in READERS:
        assert _read(db, tmp_path, reader) == 2, reader
        line = _one_line(capsys)
        assert f"--db {db}: not a readable study store (view 'history_rows' is not" in line
