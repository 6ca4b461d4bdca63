"""Running IPOPT safely from Python: Ctrl-C, CasADi's messages and option checks.

Ctrl-C
------
CasADi checks for a pending signal in IPOPT's callbacks; on SIGINT it catches the
``KeyboardInterrupt``, prints a warning and lets IPOPT return the status
``NonIpopt_Exception_Thrown``, so without help an interrupt would become a failed polish
and the program would go on. :func:`interruptible` installs, in the main thread and for
the duration of a solve, a SIGINT handler that records the signal (and raises, so that
CasADi stops IPOPT at its next check); after the solve the signal is delivered again to
the handler that was there before (``KeyboardInterrupt`` by default), so the whole polish
stops at the first interrupt: no next start, retry or re-solve. Every IPOPT solve runs
inside it, the trial solve of :func:`check_ipopt_options` too. Where SIGINT is ignored (a
pool worker) or outside the main thread nothing is installed.

CasADi's messages
-----------------
CasADi writes its warnings to ``sys.stderr``; while a solve runs in the main thread they
go to the debug log instead (``-vv`` on the command line shows them).

Options
-------
Options come from study files and ``--set``, which people share, so only the algorithmic
options of :data:`ALLOWED_OPTIONS` reach IPOPT: tolerances, iteration and time limits
(capped), the linear solver (the ones bundled with CasADi), the Hessian approximation, the
barrier and scaling strategies, initial bound pushes, warm starts, and ``print_level`` up to
:data:`MAX_PRINT_LEVEL` (one line per iteration, so output is bounded by the iterations).
Every other option is refused by name, above all those naming a file or widening output
(``output_file``, ``option_file_name``, ``print_options_documentation``, ``hsllib``,
``pardisolib``, ``derivative_test``, ...): IPOPT would open, truncate or load them.

:func:`check_ipopt_options` checks each option against the table (one :class:`InputError`
line naming the option and what is allowed), then builds a one-variable NLP with the options
and solves it once (cached per option tuple), so that a combination IPOPT refuses is one line
when the settings are made, not a ``RuntimeError`` in the middle of a study.
"""

from __future__ import annotations

import contextlib
import functools
import io
import logging
import math
import os
import re
import signal
import sys
import tempfile
import threading
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any

from planners.validation import InputError, choice, integer, real, shown

__all__ = [
    "interruptible",
    "check_ipopt_options",
    "ipopt_options",
    "ALLOWED_OPTIONS",
    "BASE_OPTIONS",
    "MAX_INT_OPTION",
    "MAX_PRINT_LEVEL",
    "MAX_SECONDS",
]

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
#: Highest ``print_level`` passed on: 5 is IPOPT's iteration table (a line per iteration);
#: above it IPOPT prints vectors and matrices every iteration (12 wrote 310 MB).
MAX_PRINT_LEVEL = 5
#: Longest ``max_cpu_time`` / ``max_wall_time`` accepted (seconds, per IPOPT solve).
MAX_SECONDS = 3600.0
#: Most iterations per solve (as ``IpoptSettings.max_iter``).
MAX_ITERATIONS = 100_000


@dataclass(frozen=True)
class _Option:
    """An allowed IPOPT option: ``kind`` "real", "int" or "choice", with its range."""

    kind: str
    low: float | None = None
    high: float | None = None
    strict: bool = False  # low is excluded
    open_high: bool = False  # high is excluded
    choices: tuple[str, ...] = ()


_POSITIVE = _Option("real", 0.0, strict=True)
_NONNEGATIVE = _Option("real", 0.0)
_FRACTION = _Option("real", 0.0, 0.5, strict=True)
_YES_NO = _Option("choice", choices=("yes", "no"))
_ORACLES = ("probing", "loqo", "quality-function")

#: The IPOPT options a study may set (IPOPT's documented names and ranges, capped where a
#: value could run for hours or print without bound). Anything else is refused.
ALLOWED_OPTIONS: dict[str, _Option] = {
    # termination
    "tol": _POSITIVE,
    "max_iter": _Option("int", 0, MAX_ITERATIONS),
    "max_cpu_time": _Option("real", 0.0, MAX_SECONDS, strict=True),
    "max_wall_time": _Option("real", 0.0, MAX_SECONDS, strict=True),
    "dual_inf_tol": _POSITIVE,
    "constr_viol_tol": _POSITIVE,
    "compl_inf_tol": _POSITIVE,
    "acceptable_tol": _POSITIVE,
    "acceptable_iter": _Option("int", 0, 1000),
    "acceptable_dual_inf_tol": _POSITIVE,
    "acceptable_constr_viol_tol": _POSITIVE,
    "acceptable_compl_inf_tol": _POSITIVE,
    "acceptable_obj_change_tol": _NONNEGATIVE,
    "diverging_iterates_tol": _POSITIVE,
    "mu_target": _NONNEGATIVE,
    # output, bounded
    "print_level": _Option("int", 0, MAX_PRINT_LEVEL),
    "print_frequency_iter": _Option("int", 1, MAX_ITERATIONS),
    # linear solver: the ones inside CasADi's IPOPT (the others load a library by name)
    "linear_solver": _Option("choice", choices=("mumps", "spral")),
    "mumps_pivtol": _Option("real", 0.0, 1.0),
    # Hessian
    "hessian_approximation": _Option("choice", choices=("exact", "limited-memory")),
    "limited_memory_max_history": _Option("int", 0, 1000),
    "limited_memory_update_type": _Option("choice", choices=("bfgs", "sr1")),
    # barrier parameter
    "mu_strategy": _Option("choice", choices=("monotone", "adaptive")),
    "mu_oracle": _Option("choice", choices=_ORACLES),
    "fixed_mu_oracle": _Option("choice", choices=(*_ORACLES, "average_compl")),
    "mu_init": _POSITIVE,
    "mu_max": _POSITIVE,
    "mu_min": _POSITIVE,
    "barrier_tol_factor": _POSITIVE,
    "mu_linear_decrease_factor": _Option("real", 0.0, 1.0, strict=True, open_high=True),
    "mu_superlinear_decrease_power": _Option("real", 1.0, 2.0, strict=True, open_high=True),
    "mehrotra_algorithm": _YES_NO,
    # scaling
    "nlp_scaling_method": _Option("choice", choices=("none", "gradient-based")),
    "nlp_scaling_max_gradient": _POSITIVE,
    "obj_scaling_factor": _POSITIVE,
    # initialisation and bounds
    "bound_push": _POSITIVE,
    "bound_frac": _FRACTION,
    "slack_bound_push": _POSITIVE,
    "slack_bound_frac": _FRACTION,
    "bound_mult_init_val": _POSITIVE,
    "constr_mult_init_max": _NONNEGATIVE,
    "bound_relax_factor": _NONNEGATIVE,
    "honor_original_bounds": _YES_NO,
    "fixed_variable_treatment": _Option(
        "choice", choices=("make_parameter", "make_constraint", "relax_bounds")
    ),
    # line search
    "max_soc": _Option("int", 0, 100),
    "accept_every_trial_step": _YES_NO,
    "alpha_for_y": _Option(
        "choice",
        choices=(
            "primal",
            "bound-mult",
            "min",
            "max",
            "full",
            "min-dual-infeas",
            "safer-min-dual-infeas",
            "primal-and-full",
            "dual-and-full",
        ),
    ),
    "watchdog_shortened_iter_trigger": _Option("int", 0, 1000),
    "expect_infeasible_problem": _YES_NO,
    "check_derivatives_for_naninf": _YES_NO,
    # warm start
    "warm_start_init_point": _YES_NO,
    "warm_start_bound_push": _POSITIVE,
    "warm_start_bound_frac": _FRACTION,
    "warm_start_slack_bound_push": _POSITIVE,
    "warm_start_slack_bound_frac": _FRACTION,
    "warm_start_mult_bound_push": _POSITIVE,
}


@contextlib.contextmanager
def interruptible() -> Iterator[None]:
    """Make Ctrl-C during the block interrupt the program, not just the IPOPT solve.

    In the main thread, with SIGINT handled (not ignored), a handler records the signal
    and raises ``KeyboardInterrupt`` (CasADi turns that into a failed solve, or into
    another exception); when the block ends the previous handler is restored and, if the
    signal came, the signal is raised again for it (instead of any exception the block
    ended with), so the caller sees ``KeyboardInterrupt`` as usual. Blocks may nest. CasADi's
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
    except Exception:
        if not hit:
            raise
        # The interrupt, made another error by CasADi ("SystemError: ... returned a
        # result with an exception set"): it is raised as the interrupt below.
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


def _name(key: Any) -> str:
    """An option name as shown in an error (one line, cut)."""
    return shown(key, 60).strip("'")


def ipopt_options(opts: Any) -> tuple[tuple[str, Any], ...]:
    """``opts`` (pairs or a dict) as sorted (name, value) pairs of finite numbers or
    strings, checked by :func:`check_ipopt_options`."""
    if isinstance(opts, dict):
        opts = tuple(opts.items())
    try:
        opts = tuple(sorted((str(k), v) for k, v in opts))
        hash(opts)
    except (TypeError, ValueError):
        raise InputError(
            f"ipopt: ipopt_options must be (name, value) pairs of plain values, got {shown(opts)}"
        ) from None
    for key, value in opts:
        if isinstance(value, bool) or not isinstance(value, int | float | str):
            raise InputError(f"ipopt: ipopt_options.{_name(key)}: must be a number or a string")
        if isinstance(value, float) and not math.isfinite(value):
            raise InputError(f"ipopt: ipopt_options.{_name(key)}: must be finite, got {value}")
    if len({k for k, _ in opts}) != len(opts):
        raise InputError(f"ipopt: ipopt_options: an option given twice, got {shown(opts)}")
    return check_ipopt_options(opts)


def check_ipopt_options(opts: tuple[tuple[str, Any], ...]) -> tuple[tuple[str, Any], ...]:
    """The options checked against :data:`ALLOWED_OPTIONS`, then by IPOPT once per tuple.

    Parameters
    ----------
    opts : tuple of (str, value)
        Sorted (name, value) pairs, values finite numbers or strings.

    Returns
    -------
    tuple of (str, value)
        The same pairs, real-valued options as floats.

    Raises
    ------
    InputError
        An option not on the allow-list (one line naming it and listing the allowed ones),
        a value of the wrong type or out of range, an integer beyond a C int, or options
        with which IPOPT cannot solve a one-variable problem (``Invalid_Option``).
    """
    for key, value in opts:
        if isinstance(value, int) and not isinstance(value, bool) and abs(value) > MAX_INT_OPTION:
            raise InputError(
                f"ipopt: ipopt_options.{_name(key)}: integers must lie "
                f"within +-{MAX_INT_OPTION} (write a real number as 1e30), got {shown(value)}"
            )
    opts = tuple((key, _allowed(key, value)) for key, value in opts)
    if opts:
        _check_cached(opts)
    return opts


def _allowed(key: str, value: Any) -> Any:
    """``value`` of the allowed option ``key`` (reals as float), or one line why not."""
    option = ALLOWED_OPTIONS.get(key) if isinstance(key, str) else None
    if option is None:
        raise InputError(
            f"ipopt: ipopt_options.{_name(key)}: not an option swarmpath "
            "passes to IPOPT (no option that names a file or widens output is); allowed: "
            + ", ".join(sorted(ALLOWED_OPTIONS))
        )
    where, name = "ipopt", f"ipopt_options.{_name(key)}"
    if option.kind == "int":
        return integer(value, where, name, minimum=option.low, maximum=option.high)
    if option.kind == "real":
        x = real(value, where, name, minimum=option.low, maximum=option.high, strict=option.strict)
        if option.open_high and x == option.high:
            raise InputError(f"{where}: {name}: must be < {option.high:g}, got {shown(value)}")
        return x
    return choice(value, option.choices, where, name)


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
            with interruptible():  # CasADi would turn Ctrl-C into a failed trial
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
