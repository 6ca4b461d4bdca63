"""Every file reader refuses what is not a regular file and reads no more than its limit,
whatever size the file claims (group 3): a FIFO must not block, /dev/zero must not be read
without end."""

from __future__ import annotations

import os
import socket
from collections.abc import Callable
from pathlib import Path

import pytest


def _fifo(path: Path) -> None:
    os.mkfifo(path)


def _link(target: str) -> Callable[[Path], None]:
    return lambda path: path.symlink_to(target)


def _link_fifo(path: Path) -> None:
    fifo = path.with_name(path.name + ".fifo")
    os.mkfifo(fifo)
    path.symlink_to(fifo)


def _directory(path: Path) -> None:
    path.mkdir()


def _socket(path: Path) -> None:
    sock = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    sock.bind(str(path))  # the file stays after close; nothing listens
    sock.close()


def _sparse(path: Path) -> None:
    """A file claiming 1 GiB (sparse: it costs no disk)."""
    with path.open("wb") as f:
        f.truncate(1 << 30)


KINDS: dict[str, Callable[[Path], None]] = {
    "fifo": _fifo,
    "link-to-fifo": _link_fifo,
    "dev-zero": _link("/dev/zero"),
    "dev-urandom": _link("/dev/urandom"),
    "dev-null": _link("/dev/null"),
    "directory": _directory,
    "socket": _socket,
    "sparse-1gib": _sparse,
}

STUDY_WITH_SCENARIO = """
name = "hostile-scenario"
seed = 1
runs = 1
[[problems]]
scenario = "{scenario}"
[[solvers]]
name = "vpso"
particles = 4
iterations = 2
"""


def _argv(reader: str, path: Path, tmp_path: Path) -> list[str]:
    out = ["--json", str(tmp_path / "out.json")]
    if reader == "study-scenario":
        study = tmp_path / "uses.toml"
        study.write_text(STUDY_WITH_SCENARIO.format(scenario=path))
        return ["study", str(study), "--db", str(tmp_path / "s.db"), "--workers", "1"]
    return {
        "track-path": ["track", "paper", "--path", str(path), *out],
        "plan-scenario": [
            "plan",
            str(path),
            "--solver",
            "vpso",
            "--iterations",
            "2",
            "--particles",
            "4",
            *out,
        ],
        "track-scenario": ["track", str(path), "--solver", "vpso", "--iterations", "2", *out],
        "study-file": ["study", str(path), "--db", str(tmp_path / "s.db"), "--workers", "1"],
        "studies-show": ["studies", str(path)],
    }[reader]


SUFFIX = {"track-path": ".json"}
READERS = ["track-path", "plan-scenario", "track-scenario", "study-file", "studies-show"]
READERS += ["study-scenario"]


@pytest.mark.parametrize("kind", KINDS, ids=str)
@pytest.mark.parametrize("reader", READERS, ids=str)
def test_reader(reader, kind, tmp_path, cli, bounded, refused):
    """One line naming the file, status 2, nothing written, and no hang."""
    path = tmp_path / f"hostile{SUFFIX.get(reader, '.toml')}"
    KINDS[kind](path)
    line = refused(bounded(lambda: cli(_argv(reader, path, tmp_path)), timeout=60))
    assert path.name in line
    assert not (tmp_path / "out.json").exists() and not (tmp_path / "s.db").exists()
