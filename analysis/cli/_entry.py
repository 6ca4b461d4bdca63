"""Ctrl-C for the whole command: recorded from the start of ``console()`` to the exit.

While a command runs, SIGINT is recorded and raises ``KeyboardInterrupt`` as Python's
own handler does; once recorded, any error the command ends with (a library that turned
the interrupt into an ``ImportError``, as numpy does when it lands in its import) is an
interrupt: one line, status 130. Code that swallows the ``KeyboardInterrupt`` cannot keep
the command going: where Python drops it ("Exception ignored in" a weakref callback) the
process exits at once, and in any case (a C library that catches it) :data:`GRACE_S`
seconds after the first SIGINT, with 130: stores are SQLite transactions and files are
written whole or not at all, so nothing is half-done. The first SIGINT also gives the
signal back to the system: a second Ctrl-C ends the process at once. After the command is
done, a SIGINT exits with 130 at once.
"""

from __future__ import annotations

import os
import signal
import sys

# No typing import: this module runs before any other of ours (see the package's).

__all__ = ["INTERRUPTED_STATUS", "GRACE_S", "Interrupts", "interrupted_line"]

#: Exit status after Ctrl-C (128 + SIGINT).
INTERRUPTED_STATUS = 130
#: Seconds a command has after its first SIGINT to stop by itself (stopping pool workers
#: and closing a store take a few hundredths); then it exits at once.
GRACE_S = 0.8


def interrupted_line(prog: str) -> str:
    """The one line a command interrupted by Ctrl-C prints on stderr."""
    return f"{prog}: interrupted"


class Interrupts:
    """A block during which SIGINT is recorded (:attr:`tripped`) and raises
    ``KeyboardInterrupt``.

    Nothing is installed outside the main thread, or where SIGINT is not Python's default
    handler (ignored, as in a background job started by a shell, or a caller's own
    handler); a block inside another one shares the outer one's record. With
    ``late_exit``, a SIGINT after the block exits with 130 at once.
    """

    _armed: Interrupts | None = None  # the outermost block that installed its handler

    def __init__(self, *, late_exit: bool = False) -> None:
        self.late_exit = late_exit
        self._tripped = False
        self._outer: Interrupts | None = None
        self._previous: object = None
        self._deadline: object = None

    @classmethod
    def any_tripped(cls) -> bool:
        """Whether a SIGINT was recorded by the block running now."""
        return cls._armed is not None and cls._armed._tripped

    @property
    def tripped(self) -> bool:
        """Whether a SIGINT came during the block (or the block around it)."""
        return (self._outer or self)._tripped

    def _record(self, signum: int, frame: object) -> None:
        if not self._tripped:
            self._tripped = True
            # A second Ctrl-C ends the process, even in code that never returns.
            signal.signal(signal.SIGINT, signal.SIG_DFL)
            if self.late_exit:  # the command itself, not a caller's main() in-process
                self._deadline = _exit_later(GRACE_S)
        raise KeyboardInterrupt

    def _unraisable(self, info: object) -> None:
        """An interrupt raised where Python can only print it ("Exception ignored in", a
        weakref callback during an import): lost, so the command exits now, or (called
        in-process) it was recorded; the rest as before."""
        if not (self._tripped and isinstance(info.exc_value, KeyboardInterrupt)):
            self._hook(info)
        elif self.late_exit:
            _exit_now(signal.SIGINT, None)

    def __enter__(self) -> Interrupts:
        if Interrupts._armed is not None:
            self._outer = Interrupts._armed
            return self
        if signal.getsignal(signal.SIGINT) is not signal.default_int_handler:
            return self
        try:
            self._previous = signal.signal(signal.SIGINT, self._record)
        except ValueError:  # not the main thread: signals are not ours to handle
            return self
        self._hook, sys.unraisablehook = sys.unraisablehook, self._unraisable
        Interrupts._armed = self
        return self

    def __exit__(self, *exc: object) -> None:
        if Interrupts._armed is not self:
            return
        Interrupts._armed = None
        sys.unraisablehook = self._hook
        if not self.late_exit:
            signal.signal(signal.SIGINT, self._previous)
        elif not self._tripped:  # else SIGINT is the system's now (see _record)
            signal.signal(signal.SIGINT, _exit_now)
        if self._deadline is not None:  # the command stopped by itself: it says so
            self._deadline.cancel()


def _exit_later(seconds: float) -> object:
    """A started timer that exits with 130 in ``seconds`` unless cancelled."""
    import threading

    def stop() -> None:
        _exit_now(signal.SIGINT, None)

    timer = threading.Timer(seconds, stop)
    timer.daemon = True
    timer.name = "swarmpath-interrupt-deadline"
    timer.start()
    return timer


def _exit_now(signum: int, frame: object) -> None:
    """SIGINT once the command is done: its output flushed, one line, status 130."""
    try:
        sys.stdout.flush()
    except (OSError, ValueError):  # a closed pipe
        pass
    os.write(2, (interrupted_line("swarmpath") + "\n").encode())
    os._exit(INTERRUPTED_STATUS)
