"""Every reader of a file a user names refuses what is not a regular file without
blocking, and reads at most its documented limit whatever size the file claims (issue 29,
group 3): plans, scenarios, study files, and the source files a store's fingerprint
names. Each refusal is one line naming the file, what it should be and the limit."""

from __future__ import annotations

import os
import sys
import tempfile
import threading
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from analysis.cli import main
from analysis.harness import MAX_PLAN_BYTES, current_fingerprint, load_study, read_plan
from analysis.harness._studyfile import MAX_STUDY_BYTES
from planners import InputError
from planners.validation import read_limited
from scenarios import load_scenario
from scenarios._scenario import MAX_SCENARIO_BYTES

pytestmark = pytest.mark.skipif(sys.platform == "win32", reason="FIFOs and /dev/zero")

#: A reader that blocks fails the test after this long (it only catches a hang).
HANG = 30.0

#: (reader, its limit, what its message calls the file, a file name it takes).
READERS = {
    "plan": (read_plan, MAX_PLAN_BYTES, "plan file", "plan.json"),
    "scenario": (load_scenario, MAX_SCENARIO_BYTES, "scenario file", "scene.toml"),
    "study": (load_study, MAX_STUDY_BYTES, "study file", "study.toml"),
}
LIMITS = {MAX_PLAN_BYTES: "16 MiB", MAX_SCENARIO_BYTES: "1 MiB", MAX_STUDY_BYTES: "1 MiB"}


def _hostile(tmp_path: Path, kind: str, name: str, limit: int) -> Path:
    """A path of ``kind`` named ``name`` in ``tmp_path`` (``/dev/zero`` itself for zero)."""
    path = tmp_path / name
    if kind == "fifo":
        os.mkfifo(path)
    elif kind == "zero":
        return Path("/dev/zero")
    elif kind == "directory":
        path.mkdir()
    elif kind == "link-to-zero":
        path.symlink_to("/dev/zero")
    elif kind == "link-to-fifo":
        os.mkfifo(tmp_path / f"{name}.pipe")
        path.symlink_to(tmp_path / f"{name}.pipe")
    elif kind == "over-limit":
        with open(path, "wb") as f:  # sparse: costs no disk
            f.truncate(limit + 1)
    return path


def _call(fn, *args):
    """``fn(*args)`` in a thread: its outcome, or a failure if it blocks (a FIFO opened
    for reading waits for a writer; the test opens one to release the thread)."""
    out: dict = {}

    def run() -> None:
        try:
            out["value"] = fn(*args)
        except BaseException as exc:
            out["error"] = exc

    t = threading.Thread(target=run, daemon=True)
    t.start()
    t.join(HANG)
    if t.is_alive():
        for arg in args:
            if isinstance(arg, Path) and arg.is_fifo():  # release the blocked reader
                os.close(os.open(arg, os.O_WRONLY | os.O_NONBLOCK))
        pytest.fail(f"{fn.__name__}{args} blocked for {HANG} s")
    return out


KINDS = ["fifo", "zero", "directory", "link-to-zero", "link-to-fifo", "over-limit"]
REASONS = {
    "fifo": "not a regular file but a FIFO",
    "zero": "not a regular file but a character device",
    "directory": "not a regular file but a directory",
    "link-to-zero": "not a regular file but a character device",
    "link-to-fifo": "not a regular file but a FIFO",
    "over-limit": "too large",
}


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("reader", sorted(READERS))
def test_reader_refuses_without_blocking(tmp_path, reader, kind):
    fn, limit, what, name = READERS[reader]
    path = _hostile(tmp_path, kind, name, limit)
    error = _call(fn, path).get("error")
    assert isinstance(error, InputError), error
    named = f"--path {path}" if reader == "plan" else str(path)  # as `track --path` says
    assert str(error) == (
        f"{named}: cannot read as a {what}: {REASONS[kind]} "
        f"(a {what} is a regular file of at most {LIMITS[limit]})"
    )


@pytest.mark.parametrize("kind", KINDS)
def test_read_limited_refuses(tmp_path, kind):
    path = _hostile(tmp_path, kind, "data", 100)
    error = _call(read_limited, path, 100, "data file").get("error")
    assert str(error) == (
        f"{path}: cannot read as a data file: {REASONS[kind]} "
        "(a data file is a regular file of at most 100 bytes)"
    )


def test_read_limited_reads_up_to_its_limit_and_through_links(tmp_path):
    data = bytes(range(256)) * 4
    (tmp_path / "f").write_bytes(data)
    (tmp_path / "link").symlink_to(tmp_path / "f")
    assert read_limited(tmp_path / "f", 1024, "data file") == data
    assert read_limited(tmp_path / "link", 1024, "data file") == data
    with pytest.raises(InputError, match=r"too large \(a data file is a regular file of at most"):
        read_limited(tmp_path / "f", 1023, "data file")
    with pytest.raises(InputError, match="No such file or directory"):
        read_limited(tmp_path / "missing", 10, "data file")
    with pytest.raises(InputError, match="a name the file system refuses"):
        read_limited("a\0b", 10, "data file")


@settings(max_examples=50, deadline=None)
@given(st.binary(max_size=3000), st.integers(0, 3000))
def test_read_limited_returns_the_bytes_exactly_when_within_the_limit(data, limit):
    with tempfile.TemporaryDirectory() as where:
        path = Path(where) / "f"
        path.write_bytes(data)
        if len(data) <= limit:
            assert read_limited(path, limit, "data file") == data
        else:
            with pytest.raises(InputError, match="too large"):
                read_limited(path, limit, "data file")


@pytest.mark.skipif(not Path("/proc/self/status").exists(), reason="no procfs")
def test_read_limited_does_not_trust_the_size_a_file_claims():
    # /proc files are regular and claim size 0, yet hold hundreds of bytes: the reader
    # counts what it reads, not what stat says.
    assert os.stat("/proc/self/status").st_size == 0
    with pytest.raises(InputError, match="too large"):
        read_limited("/proc/self/status", 10, "data file")
    assert b"Name:" in read_limited("/proc/self/status", 1 << 16, "data file")


def test_fingerprint_of_a_package_with_a_fifo_is_unknown_not_a_hang(tmp_path, monkeypatch):
    # A store's fingerprint names packages whose source the reader hashes; a FIFO
    # planted as a source file gives no fingerprint (the run is left unmarked).
    pkg = tmp_path / "fifopkg"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    os.mkfifo(pkg / "trap.py")
    monkeypatch.syspath_prepend(str(tmp_path))
    assert _call(current_fingerprint, "0.1.0/fifopkg=0123456789ab") == {"value": None}


def _refused(argv: list[str], capsys) -> str:
    out = _call(main, argv)
    assert out.get("value") == 2, out
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err, err
    return lines[0]


@pytest.mark.parametrize("kind", ["fifo", "zero", "link-to-zero"])
def test_cli_refuses_hostile_files_in_one_line(tmp_path, kind, capsys):
    reason = REASONS[kind]
    plan = _hostile(tmp_path, kind, "plan.json", 0)
    line = _refused(["track", "paper", "--path", str(plan)], capsys)
    assert line == (
        f"swarmpath track: error: --path {plan}: cannot read as a plan file: {reason} "
        "(a plan file is a regular file of at most 16 MiB)"
    )
    scene = _hostile(tmp_path, kind, "scene.toml", 0)
    line = _refused(["plan", str(scene), "--solver", "vpso"], capsys)
    assert line == (
        f"swarmpath plan: error: {scene}: cannot read as a scenario file: {reason} "
        "(a scenario file is a regular file of at most 1 MiB)"
    )
    study = _hostile(tmp_path, kind, "study.toml", 0)
    line = _refused(["study", str(study), "--db", str(tmp_path / "s.db")], capsys)
    assert line == (
        f"swarmpath study: error: {study}: cannot read as a study file: {reason} "
        "(a study file is a regular file of at most 1 MiB)"
    )
    assert not (tmp_path / "s.db").exists()


def test_a_folder_named_like_a_shipped_study_does_not_hide_it(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "paper-tuning").mkdir()  # e.g. a report's output folder
    assert load_study("paper-tuning").name == "paper-tuning"
    with pytest.raises(InputError, match="not a regular file but a directory"):
        load_study(tmp_path / "paper-tuning")  # an absolute path is a file name


def test_a_plan_naming_a_fifo_as_its_scenario_says_so_with_the_plan(tmp_path):
    os.mkfifo(tmp_path / "scene.toml")
    plan = tmp_path / "plan.json"
    plan.write_text('{"scenario_source": "scene.toml", "knots": [], "tangents": []}')
    error = _call(read_plan, plan).get("error")
    assert str(error) == (
        f"--path {plan}: scenario_source: {tmp_path / 'scene.toml'}: cannot read as a scenario "
        "file: not a regular file but a FIFO (a scenario file is a regular file of at most 1 MiB)"
    )
