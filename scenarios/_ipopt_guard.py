"""Running IPOPT safely from Python: Ctrl-C, CasADi's messages and option checks.

Ctrl-C
------
CasADi checks for a pending signal in IPOPT's callbacks; on SIGINT it catches the
``KeyboardInterrupt``, prints a warning and lets IPOPT return the status
``NonIpopt_Exception_Thrown``, so without help an interrupt would become a failed polish
and the program would go on. :func:`interruptible` installs, in the main thread and for
the duration of a solve, a SIGINT handler that records the signal (and raises, so that
CasADi stops IPOPT at its next check); after the solve the signal is delivered again to
the handler that was there before (``KeyboardInterrupt`` by default). Where SIGINT is
ignored (a pool worker) or outside the main thread nothing is installed.

CasADi's messages
-----------------
CasADi writes its warnings to ``sys.stderr``; while a solve runs in the main thread they
go to the debug log instead (``-vv`` on the command line shows them).

Options
-------
:func:`check_ipopt_options` builds a one-variable NLP with the options and solves it once
(cached per option tuple), so that an unknown option, a value of the wrong type or out of
IPOPT's range, or an unavailable linear solver is one :class:`InputError` line when the
settings are made, not a ``RuntimeError`` in the middle of a study.
"""

from __future__ import annotations

import contextlib
import functools
import io
import logging
import os
import re
import signal
import sys
import tempfile
import threading
from collections.abc import Iterator
from typing import Any

from planners.validation import InputError, shown

__all__ = ["interruptible", "check_ipopt_options", "BASE_OPTIONS", "MAX_INT_OPTION"]

log = logging.getLogger(__name__)

#: The CasADi/IPOPT options every polish solver gets (the settings add to them).
BASE_OPTIONS: dict[str, Any] = {
    "print_time": False,
    "error_on_fail": False,
    "ipopt.print_level": 0,
    "ipopt.sb": "yes",
}
#: IPOPT's integer options are C ints.
MAX_INT_OPTION = 2**31 - 1


@contextlib.contextmanager
def interruptible() -> Iterator[None]:
    """Make Ctrl-C during the block interrupt the program, not just the IPOPT solve.

    In the main thread, with SIGINT handled (not ignored), a handler records the signal
    and raises ``KeyboardInterrupt`` (CasADi turns that into a failed solve); when the
    block ends the previous handler is restored and, if the signal came, the signal is
    raised again for it, so the caller sees ``KeyboardInterrupt`` as usual. CasADi's
    messages to ``sys.stderr`` during the block go to the debug log.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.getsignal(signal.SIGINT)
    if previous in (signal.SIG_IGN, None):  # ignored (a pool worker), or not from Python
        with _quiet_stderr():
            yield
        return
    hit: list[int] = []

    def record(signum: int, frame: Any) -> None:
        hit.append(signum)
        raise KeyboardInterrupt

    signal.signal(signal.SIGINT, record)
    try:
        with _quiet_stderr():
            yield
    finally:
        signal.signal(signal.SIGINT, previous)
    if hit:
        if previous is signal.default_int_handler:
            raise KeyboardInterrupt
        signal.raise_signal(signal.SIGINT)  # for the handler that was there before


@contextlib.contextmanager
def _quiet_stderr() -> Iterator[None]:
    """``sys.stderr`` into a buffer, logged at debug level afterwards."""
    buffer = io.StringIO()
    with contextlib.redirect_stderr(buffer):
        try:
            yield
        finally:
            text = buffer.getvalue().strip()
            if text:
                log.debug("casadi: %s", " ".join(text.split()))


def check_ipopt_options(opts: tuple[tuple[str, Any], ...]) -> None:
    """Refuse IPOPT options that IPOPT refuses (one line), checked once per tuple.

    Parameters
    ----------
    opts : tuple of (str, value)
        Sorted (name, value) pairs, values finite numbers or strings.

    Raises
    ------
    InputError
        An unknown option, a value IPOPT rejects, an integer beyond a C int, or options
        with which IPOPT cannot solve a one-variable problem (``Invalid_Option``).
    """
    for key, value in opts:
        if isinstance(value, int) and abs(value) > MAX_INT_OPTION:
            raise InputError(
                f"ipopt: ipopt_options.{key}: integers must lie within +-{MAX_INT_OPTION} "
                f"(write a real number as 1e30), got {shown(value)}"
            )
    if opts:
        _check_cached(opts)


#: One trial solve at a time: it points file descriptor 1 elsewhere for the process.
_TRIAL_LOCK = threading.Lock()


@functools.lru_cache(maxsize=64)
def _check_cached(opts: tuple[tuple[str, Any], ...]) -> None:
    with _TRIAL_LOCK:
        reason = _trial_solve(opts)
    if reason is not None:
        raise InputError(f"ipopt: ipopt_options: {reason}")


def _trial_solve(opts: tuple[tuple[str, Any], ...]) -> str | None:
    """Why IPOPT refuses ``opts`` on a one-variable problem, or None."""
    import casadi as ca

    x = ca.SX.sym("x")
    nlp = {"x": x, "f": (x - 1.0) ** 2}
    options = BASE_OPTIONS | {f"ipopt.{k}": v for k, v in opts}
    with _captured_stdout() as printed:
        try:
            with _quiet_stderr():
                solver = ca.nlpsol("check_options", "ipopt", nlp, options)
                solver(x0=0.0)
            status = str(solver.stats().get("return_status", "unknown"))
        except Exception as exc:  # CasADi raises RuntimeError for refused options
            status = None
            message = (str(exc).strip().splitlines() or [""])[-1]
    if status is None:
        return _explain(message, printed.getvalue(), opts)
    if status in ("Invalid_Option", "Invalid_Number_Detected", "Internal_Error"):
        return f"IPOPT cannot run with {_show(opts)} (status {status})"
    return None


def _explain(message: str, printed: str, opts: tuple[tuple[str, Any], ...]) -> str:
    """One line from CasADi's error and what IPOPT printed about it."""
    setting = re.search(r'Setting: "([^"]*)" is not a valid setting for Option: (\w+)', printed)
    if setting:
        value, key = setting.groups()
        rng = re.search(r"^\s*(\S+) (<=?) \((.*?)\) (<=?) (\S+)\s*$", printed, re.M)
        valid = re.findall(r"^\t(\S+) \(", printed, re.M)
        allowed = ""
        if rng:
            lo, op1, default, op2, hi = rng.groups()
            allowed = f" (allowed: {lo} {op1} value {op2} {hi}; default {default})"
        elif valid:
            allowed = f" (allowed: {', '.join(valid)})"
        return f"{key}: IPOPT refuses the value {shown(value)}{allowed}"
    unknown = re.search(r"No such IPOPT option: (\S+)", message)
    if unknown:
        return f"{unknown.group(1)}: not an IPOPT option"
    if "type mismatch" in message or "is_" in message:
        return f"a value of the wrong type in {_show(opts)} (IPOPT: {message.strip()[-120:]})"
    return f"IPOPT refuses {_show(opts)} ({message.strip()[-160:]})"


def _show(opts: tuple[tuple[str, Any], ...]) -> str:
    return shown(dict(opts))


@contextlib.contextmanager
def _captured_stdout() -> Iterator[io.StringIO]:
    """What C code prints on file descriptor 1 during the block (IPOPT's option errors),
    kept off the terminal."""
    out = io.StringIO()
    try:
        fd = sys.stdout.fileno()
    except (AttributeError, OSError, ValueError):  # stdout replaced by an object
        fd = 1
    try:
        sys.stdout.flush()
        _flush_c_stdio()
        saved = os.dup(fd)
    except (OSError, ValueError):  # no usable stdout: nothing to keep off it
        yield out
        return
    with tempfile.TemporaryFile(mode="w+b") as tmp:
        os.dup2(tmp.fileno(), fd)
        try:
            yield out
        finally:
            _flush_c_stdio()
            os.dup2(saved, fd)
            os.close(saved)
            tmp.seek(0)
            out.write(tmp.read().decode("utf-8", "replace"))


def _flush_c_stdio() -> None:
    """``fflush(NULL)``: what C code buffered goes out before file descriptors move."""
    import ctypes

    try:
        ctypes.CDLL(None).fflush(None)
    except (OSError, AttributeError):  # no C library to ask (not a POSIX system)
        pass
